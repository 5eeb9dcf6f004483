//! What stands behind the serial port, simulated: per wheel a DC motor with a dead zone and a
//! first-order response, the paper's PI speed loop at T_PI with saturation and anti-windup, and a
//! quantizing encoder on the motor shaft; the true pose integrated finely; and the firmware's
//! cycle structure (setpoints latched at cycle boundaries, a watchdog when the host goes quiet).

mod encoder;
mod firmware;
mod mcu;
mod motor;
pub mod node;
mod pi;
mod rng;
mod robot;
mod sim_args;

pub use encoder::Encoder;
pub use firmware::{SetpointLatch, SimRobotConfig};
pub use mcu::SimMicrocontroller;
pub use motor::Motor;
pub use pi::PiController;
pub use rng::GaussianNoise;
pub use robot::{CycleResult, SimRobot};
pub use sim_args::SimArgs;
