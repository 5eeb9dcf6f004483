/*
 * motor.h -- one PWM + one direction pin per motor (L298N-style shield).
 * Signed command in PWM counts: + = the wheel drives the robot forward.
 */
#ifndef APFNAV_MOTOR_H
#define APFNAV_MOTOR_H
#include <stdint.h>
void motors_begin();
void motor_right_set(int16_t pwm);
void motor_left_set(int16_t pwm);
#endif
