/*
 * encoder.h -- quadrature wheel encoders counted on external interrupts.
 *
 * Both channels of each encoder are on interrupt pins and every edge is
 * counted (x4 decoding): 12 counts per motor revolution, 576 per wheel
 * revolution. At the top speed of 12 rad/s that is ~1100 edges/s per wheel,
 * far below what the ISR (a few microseconds) can take.
 */
#ifndef APFNAV_ENCODER_H
#define APFNAV_ENCODER_H
#include <stdint.h>

void encoders_begin();
/* Counts since boot (wrap-around safe when subtracted as int32). Read with
 * interrupts briefly off: a 32-bit read is 4 instructions on the AVR and an
 * edge in the middle would tear it. */
int32_t encoder_right_count();
int32_t encoder_left_count();
/* Edges that jumped two states at once (both pins changed between two ISRs):
 * a sign of lost counts; reported as FAULT. */
uint16_t encoder_errors();
#endif
