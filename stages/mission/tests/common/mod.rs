//! What the mission's integration tests share.

use scenario::Scenario;
use std::path::Path;

/// A shipped scenario, by file name under scenarios/.
pub fn load(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}")).0
}
