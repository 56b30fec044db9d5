//! The typed system configuration (`sim-assets/config/rowpilot.toml` is the embedded default).

use rowpilot_config::Validate;
use serde::Deserialize;

/// The embedded default configuration.
pub const DEFAULT_TOML: &str = include_str!("../../../sim-assets/config/rowpilot.toml");

/// The whole configuration file.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SystemConfig {
    /// Bus settings.
    pub bus: BusSection,
    /// Recorder settings.
    pub recorder: RecorderSection,
    /// The row Kalman filter (thesis 3.4).
    pub filter: rowpilot_estimation::RowFilterConfig,
    /// Wheel odometry (thesis 4.4).
    pub odometry: rowpilot_estimation::OdometryConfig,
    /// The state machine and its controllers (thesis 3.2, 5.6, 5.7).
    pub nav: rowpilot_control::NavConfig,
}

/// `[bus]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BusSection {
    /// Namespace of every service.
    pub namespace: String,
}

impl Default for BusSection {
    fn default() -> Self {
        BusSection {
            namespace: "default".into(),
        }
    }
}

/// `[recorder]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderSection {
    /// "none", "lz4" or "zstd".
    pub compression: String,
    /// Chunk size target (bytes).
    pub chunk_size_bytes: u64,
    /// Longest time span of a chunk (s).
    pub flush_interval_s: f64,
}

impl Default for RecorderSection {
    fn default() -> Self {
        RecorderSection {
            compression: "none".into(),
            chunk_size_bytes: 4 * 1024 * 1024,
            flush_interval_s: 1.0,
        }
    }
}

impl Validate for SystemConfig {
    fn validate(&self) -> Result<(), (String, String)> {
        if self.bus.namespace.is_empty()
            || self
                .bus
                .namespace
                .contains(|c: char| c.is_whitespace() || c == '/')
        {
            return Err((
                "bus.namespace".into(),
                "must be a non-empty word without spaces or '/'".into(),
            ));
        }
        self.recorder
            .compression
            .parse::<rowpilot_log::Compression>()
            .map_err(|e| ("recorder.compression".to_string(), e))?;
        if self.recorder.chunk_size_bytes < 1024 {
            return Err((
                "recorder.chunk_size_bytes".into(),
                "must be at least 1024".into(),
            ));
        }
        if !(self.recorder.flush_interval_s.is_finite() && self.recorder.flush_interval_s > 0.0) {
            return Err((
                "recorder.flush_interval_s".into(),
                "must be a positive number of seconds".into(),
            ));
        }
        self.filter
            .validate()
            .map_err(|e| ("filter".to_string(), e))?;
        self.odometry
            .validate()
            .map_err(|e| ("odometry".to_string(), e))?;
        self.nav.validate().map_err(|e| ("nav".to_string(), e))?;
        Ok(())
    }
}

impl SystemConfig {
    /// Loads `path`, or the embedded default when `None`.
    pub fn load(path: Option<&std::path::Path>) -> Result<Self, rowpilot_config::ConfigError> {
        match path {
            Some(p) => rowpilot_config::load_validated(p),
            None => rowpilot_config::from_str_validated(
                DEFAULT_TOML,
                "<embedded sim-assets/config/rowpilot.toml>",
            ),
        }
    }

    /// The recorder options this configuration describes (validated before).
    pub fn recorder_options(&self) -> rowpilot_log::RecorderOptions {
        rowpilot_log::RecorderOptions {
            compression: self.recorder.compression.parse().unwrap_or_default(),
            chunk_size: self.recorder.chunk_size_bytes,
            flush_interval_ns: (self.recorder.flush_interval_s * 1e9) as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_equals_the_documented_defaults() {
        assert_eq!(SystemConfig::load(None).unwrap(), SystemConfig::default());
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = rowpilot_config::from_str_validated::<SystemConfig>(
            "[recorder]\ncompression = \"gzip\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert_eq!(e.key(), Some("recorder.compression"));
        let e = rowpilot_config::from_str_validated::<SystemConfig>(
            "[bus]\nnamespce = \"a\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("x.toml:2:"), "{e}");
        let e =
            rowpilot_config::from_str_validated::<SystemConfig>("[nav.row]\nk2 = 1.5\n", "x.toml")
                .unwrap_err();
        assert!(e.to_string().contains("k2"), "{e}");
        let e = rowpilot_config::from_str_validated::<SystemConfig>("[filter]\nq = 1\n", "x.toml")
            .unwrap_err();
        assert!(e.to_string().contains("filter.q"), "{e}");
    }
}
