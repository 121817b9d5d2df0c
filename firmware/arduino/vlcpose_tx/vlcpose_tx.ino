// vlcpose transmitter for the LED at vertex P1: repeats one VLC frame forever, one chip per
// timer tick, on LED_PIN (which drives the constant-current LED driver's dimming input).
//
// Set the luminaire below (millimetres, broadcast order P1..P4), the id, and CHIP_RATE_HZ
// (the receiver's frame rate divided by 2 to 4: 750 Hz for a 1500 fps camera region of
// interest). The frame encoder is the portable C99 one in ../../vlc_frame.c; copy
// vlc_frame.c and vlc_frame.h next to this sketch (the Arduino IDE compiles the sketch folder).

extern "C" {
#include "vlc_frame.h"
}

static const int LED_PIN = 9;
static const unsigned long CHIP_RATE_HZ = 750;
static const int32_t VERTICES_MM[4][3] = {{0, 0, 1750}, {0, 400, 1750}, {400, 400, 1750}, {400, 0, 1750}};
static const uint16_t LUMINAIRE_ID = 1;

static uint8_t chips[VLC_FRAME_CHIPS];
static volatile unsigned next_chip = 0;

// Timer1 compare interrupt (16 MHz AVR): one chip per tick.
ISR(TIMER1_COMPA_vect)
{
    digitalWrite(LED_PIN, chips[next_chip] ? HIGH : LOW);
    next_chip = (next_chip + 1u) % VLC_FRAME_CHIPS;
}

void setup()
{
    pinMode(LED_PIN, OUTPUT);
    if (vlc_encode(VERTICES_MM, LUMINAIRE_ID, chips) != VLC_OK) {
        // A luminaire the frame cannot carry: stay lit and do not transmit.
        digitalWrite(LED_PIN, HIGH);
        return;
    }
    noInterrupts();
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11);            // CTC mode, prescaler 8: 2 MHz
    OCR1A = (uint16_t)(2000000UL / CHIP_RATE_HZ - 1);
    TIMSK1 = _BV(OCIE1A);
    interrupts();
}

void loop()
{
}
