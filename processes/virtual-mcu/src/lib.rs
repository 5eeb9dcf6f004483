//! virtual-mcu
