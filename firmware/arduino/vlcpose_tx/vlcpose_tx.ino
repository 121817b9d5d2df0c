// vlcpose transmitter for the LED at vertex P1: repeats one VLC frame (docs/vlc-frame.md) forever,
// one chip per Timer1 compare match, on pin 9, which drives the constant-current LED driver's
// dimming input.
//
// Set the luminaire (millimetres, broadcast order P1..P4) and its id with the two lines that
// `vlcpose firmware-config --site SITE --id N` prints, and CHIP_RATE_HZ: the receiver's samples
// per second divided by 2 to 4 (750 for the paper's 1500 fps camera region of interest, some kHz
// for a phone camera's rolling shutter, whose rows are the samples). A luminaire the frame cannot
// carry, an id out of range or a rate outside 245 Hz to 32 kHz (where the timer makes it within
// 0.1 %) stops the build with a message. The frame encoder is the portable C99 one in
// ../../vlc_frame.c: copy vlc_frame.c and vlc_frame.h next to this sketch (the Arduino IDE
// compiles the sketch folder).

#include "vlc_frame.h"

static constexpr int32_t VERTICES_MM[4][3] = {{0, 0, 1750}, {0, 400, 1750}, {400, 400, 1750}, {400, 0, 1750}};
static constexpr int32_t LUMINAIRE_ID = 1;
static constexpr uint32_t CHIP_RATE_HZ = 750;

VLC_CHECK_CONFIG(VERTICES_MM, LUMINAIRE_ID);

// Timer1 counts the CPU clock itself (no prescaler) and the compare match sets or clears OC1A,
// which is pin 9: every chip edge falls on its exact cycle whatever the CPU is doing, as another
// interrupt (millis()'s Timer0) only delays the ISR that prepares the next chip, never the edge.
static const int LED_PIN = 9;
static constexpr uint32_t TICKS = (F_CPU + CHIP_RATE_HZ / 2) / CHIP_RATE_HZ;  // cycles a chip, rounded
static_assert(TICKS <= 65536, "CHIP_RATE_HZ too low: Timer1 counts at most 65536 cycles a chip (245 Hz at 16 MHz)");
// 500 cycles leave room for this ISR and Timer0's (under 100 each) between two matches, and keep the
// rounding of TICKS within 0.5 / 500 = 0.1 % of CHIP_RATE_HZ.
static_assert(TICKS >= 500, "CHIP_RATE_HZ too high: a chip needs at least 500 cycles (32 kHz at 16 MHz)");

static uint8_t chips[VLC_FRAME_CHIPS];
static uint16_t next_chip;  // the chip the next compare match outputs

// COM1A1:COM1A0 = 11 sets OC1A on the next compare match, 10 clears it (CTC mode, WGM11:10 = 0).
static inline uint8_t output_on_match(uint8_t chip)
{
    return chip ? _BV(COM1A1) | _BV(COM1A0) : _BV(COM1A1);
}

// Runs just after a match has output one chip: arms the following one.
ISR(TIMER1_COMPA_vect)
{
    TCCR1A = output_on_match(chips[next_chip]);
    if (++next_chip == VLC_FRAME_CHIPS) {
        next_chip = 0;
    }
}

void setup()
{
    pinMode(LED_PIN, OUTPUT);  // OC1A reaches the pin only while it is an output
    // VLC_CHECK_CONFIG has checked what vlc_encode checks; this guards against the two drifting.
    if (vlc_encode(VERTICES_MM, (uint16_t)LUMINAIRE_ID, chips) != VLC_OK) {
        digitalWrite(LED_PIN, HIGH);  // lit and silent: no frame rather than a wrong one
        return;
    }
    noInterrupts();
    TCCR1B = 0;  // stop Timer1, which the core's init() set up for analogWrite()
    TCNT1 = 0;
    OCR1A = (uint16_t)(TICKS - 1);
    TCCR1A = output_on_match(chips[0]);
    next_chip = 1;
    TIFR1 = _BV(OCF1A);
    TIMSK1 = _BV(OCIE1A);
    TCCR1B = _BV(WGM12) | _BV(CS10);  // CTC on OCR1A, clock / 1
    interrupts();
}

void loop()
{
}
