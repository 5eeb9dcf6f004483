//! The optional parts of `apf-nav` (cargo features of the launcher, on by default), and what
//! to tell someone who asks for one this binary was built without.

/// A part that a lean build (`cargo build --release --no-default-features`) leaves out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OptionalPart {
    /// The launch file's slot that starts it.
    pub slot: &'static str,
    /// The cargo feature of the launcher that builds it.
    pub feature: &'static str,
    /// What it is, for messages.
    pub what: &'static str,
    /// Whether this binary has it.
    pub built: bool,
}

/// The live Foxglove WebSocket bridge (the Foxglove SDK).
pub const FOXGLOVE: OptionalPart = OptionalPart {
    slot: "foxglove",
    feature: "foxglove",
    what: "the Foxglove bridge",
    built: cfg!(feature = "foxglove"),
};

/// The Zenoh bridge (and with it every `impl = "remote"` slot).
pub const ZENOH: OptionalPart = OptionalPart {
    slot: "zenoh",
    feature: "zenoh",
    what: "the Zenoh bridge",
    built: cfg!(feature = "zenoh"),
};

/// Every optional part, in the order `--version` lists them.
pub const ALL: [OptionalPart; 2] = [FOXGLOVE, ZENOH];

impl OptionalPart {
    /// Why a `SLOT.impl = "builtin"` cannot start here, with the command that builds it in.
    pub fn not_built(&self) -> String {
        format!(
            "this apf-nav was built without {} (cargo feature `{}`); build it in with \
             `cargo build --release --features {}` and run that binary",
            self.what, self.feature, self.feature
        )
    }
}

/// The features this binary was built with, as `--version` prints them ("none" for a lean build).
pub fn built_list() -> String {
    let built: Vec<&str> = ALL.iter().filter(|p| p.built).map(|p| p.feature).collect();
    if built.is_empty() {
        "none".into()
    } else {
        built.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_feature_and_the_cargo_command() {
        let m = ZENOH.not_built();
        assert!(m.contains("cargo feature `zenoh`"), "{m}");
        assert!(m.contains("cargo build --release --features zenoh"), "{m}");
    }

    #[test]
    fn the_built_list_follows_the_features() {
        let list = built_list();
        assert_eq!(
            list.contains("foxglove"),
            cfg!(feature = "foxglove"),
            "{list}"
        );
        assert_eq!(list.contains("zenoh"), cfg!(feature = "zenoh"), "{list}");
    }
}
