//! The range-sensor node: telemetry in (the simulated robot's true pose at the cycle's sample
//! time), one scan of the scenario's world out (`stages::SensorStage`, `plant::Scanner`),
//! served by the runtime's stage runner.

pub mod node;
