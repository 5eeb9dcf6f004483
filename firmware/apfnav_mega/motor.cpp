#include <Arduino.h>
#include "config.h"
#include "motor.h"

static void drive(uint8_t pwm_pin, uint8_t dir_pin, int16_t pwm, bool invert) {
  if (invert) pwm = -pwm;
  if (pwm > PWM_MAX) pwm = PWM_MAX;
  if (pwm < -PWM_MAX) pwm = -PWM_MAX;
  /* Direction first, then the duty: the bridge never sees the new duty with
   * the old direction for longer than one instruction. */
  digitalWrite(dir_pin, pwm >= 0 ? HIGH : LOW);
  analogWrite(pwm_pin, (uint8_t)(pwm >= 0 ? pwm : -pwm));
}

void motors_begin() {
  pinMode(MOTOR_RIGHT_DIR_PIN, OUTPUT);
  pinMode(MOTOR_LEFT_DIR_PIN, OUTPUT);
  pinMode(MOTOR_RIGHT_PWM_PIN, OUTPUT);
  pinMode(MOTOR_LEFT_PWM_PIN, OUTPUT);
  motor_right_set(0);
  motor_left_set(0);
}

void motor_right_set(int16_t pwm) { drive(MOTOR_RIGHT_PWM_PIN, MOTOR_RIGHT_DIR_PIN, pwm, MOTOR_RIGHT_INVERT); }
void motor_left_set(int16_t pwm) { drive(MOTOR_LEFT_PWM_PIN, MOTOR_LEFT_DIR_PIN, pwm, MOTOR_LEFT_INVERT); }
