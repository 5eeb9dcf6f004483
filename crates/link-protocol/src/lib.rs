//! Wire protocol between the host and the microcontroller.
