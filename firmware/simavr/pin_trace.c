/* Runs firmware for an Arduino Uno in simavr and prints its LED pin, for tests/vlc/test_firmware.py.
 *
 *   pin_trace FIRMWARE.elf SECONDS
 *
 * Simulates an ATmega328P at 16 MHz for SECONDS of simulated time and prints "CYCLE LEVEL" for
 * the level of pin 9 (PB1, OC1A) at cycle 0 and at every change after it, then "end CYCLE".
 * A change is timestamped with the CPU cycle at which simavr applies it: simavr updates the
 * timers between instructions, so a timer-driven edge shows up to one instruction (4 cycles)
 * late. Exits 1 if the firmware cannot be loaded or the simulated CPU stops or crashes. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include <simavr/avr_ioport.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>

static const unsigned long FREQUENCY_HZ = 16000000UL;

static avr_t *avr;
static unsigned level;

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    /* simavr also notifies writes that leave the pin as it was. */
    if ((value & 1u) != level) {
        level = value & 1u;
        printf("%llu %u\n", (unsigned long long)avr->cycle, level);
    }
}

/* simavr's own logger writes to stdout ("Loaded 1646 .text ..."), which is the trace. */
static void log_to_stderr(struct avr_t *from, const int log_level, const char *format, va_list ap)
{
    (void)from;
    if (log_level <= LOG_ERROR) {
        vfprintf(stderr, format, ap);
    }
}

int main(int argc, char **argv)
{
    elf_firmware_t firmware;
    char *end;
    double seconds;
    avr_cycle_count_t stop;

    if (argc != 3 || (seconds = strtod(argv[2], &end)) <= 0 || *end != '\0') {
        fprintf(stderr, "usage: pin_trace FIRMWARE.elf SECONDS (simulated time, > 0)\n");
        return 1;
    }
    avr_global_logger_set(log_to_stderr);
    if (elf_read_firmware(argv[1], &firmware) != 0) {
        fprintf(stderr, "pin_trace: cannot read %s as an AVR ELF\n", argv[1]);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr || avr_init(avr) != 0) {
        fprintf(stderr, "pin_trace: simavr has no ATmega328P\n");
        return 1;
    }
    avr_load_firmware(avr, &firmware);
    avr->frequency = FREQUENCY_HZ; /* the ELF does not carry it */
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1), pin_changed, NULL);
    printf("0 %u\n", level);
    stop = (avr_cycle_count_t)(seconds * (double)FREQUENCY_HZ);
    while (avr->cycle < stop) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "pin_trace: the simulated CPU %s at cycle %llu\n", state == cpu_Done ? "stopped" : "crashed",
                    (unsigned long long)avr->cycle);
            return 1;
        }
    }
    printf("end %llu\n", (unsigned long long)avr->cycle);
    return 0;
}
