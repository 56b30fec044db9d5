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
    /// The Roboteq MDC2230 driver (thesis 4.3–4.4, roboteq.md).
    pub roboteq: RoboteqSection,
    /// The vision node (absent: the defaults for the field, `VisionConfig::for_field`; in a simulated run a
    /// section that leaves `row_spacing_m` unset gets the field's, see `simrun::vision_for`).
    pub vision: Option<rowpilot_nodes::nodes::VisionConfig>,
}

/// `[roboteq]`: the motor controller link. Defaults are roboteq.md §2.3's proposals.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RoboteqSection {
    /// Controller serial watchdog (ms, 1–65000; 0 is refused: it would disable the watchdog).
    pub rwd_ms: u16,
    /// Wheel command period (ms).
    pub command_period_ms: u64,
    /// Upstream command age after which the wheels are commanded to zero (ms).
    pub cmd_stale_ms: u64,
    /// Telemetry silence after which the link is stale and a stop is demanded (ms).
    pub tel_stale_ms: u64,
    /// Telemetry stream: one history query every this many ms.
    pub telemetry_ms: u16,
    /// Reply timeout of one request (ms).
    pub reply_timeout_ms: u64,
    /// Controller channel of the left wheel.
    pub left_channel: u8,
    /// Controller channel of the right wheel.
    pub right_channel: u8,
    /// Encoder pulses per motor revolution (`^EPPR`).
    pub eppr: u32,
    /// Wheel rad/s per motor RPM (thesis eq. 4.1: 0.0143).
    pub rad_s_per_rpm: f64,
    /// The left motor turns backwards for a positive command.
    pub invert_left: bool,
    /// The right motor turns backwards for a positive command.
    pub invert_right: bool,
    /// `?FID` must start with this.
    pub fid_prefix: String,
}

impl Default for RoboteqSection {
    fn default() -> Self {
        let d = rowpilot_roboteq::DriverConfig::default();
        RoboteqSection {
            rwd_ms: d.rwd_ms,
            command_period_ms: d.command_period.as_millis() as u64,
            cmd_stale_ms: d.cmd_stale.as_millis() as u64,
            tel_stale_ms: d.tel_stale.as_millis() as u64,
            telemetry_ms: d.telemetry_ms,
            reply_timeout_ms: d.reply_timeout.as_millis() as u64,
            left_channel: d.left.channel,
            right_channel: d.right.channel,
            eppr: d.left.scale.eppr,
            rad_s_per_rpm: d.left.scale.rad_s_per_rpm,
            invert_left: false,
            invert_right: false,
            fid_prefix: d.fid_prefix,
        }
    }
}

impl RoboteqSection {
    fn check(&self) -> Result<(), (String, String)> {
        let err = |k: &str, m: &str| Err((format!("roboteq.{k}"), m.to_string()));
        if !(1..=65000).contains(&self.rwd_ms) {
            return err(
                "rwd_ms",
                "must be 1–65000 ms (0 would disable the controller's watchdog)",
            );
        }
        if !(10..=1000).contains(&self.command_period_ms) {
            return err("command_period_ms", "must be 10–1000 ms");
        }
        if self.cmd_stale_ms <= self.command_period_ms {
            return err("cmd_stale_ms", "must be longer than command_period_ms");
        }
        if self.rwd_ms as u64 <= self.command_period_ms {
            return err(
                "rwd_ms",
                "must be longer than command_period_ms, or the watchdog trips while driving",
            );
        }
        if !(1..=1000).contains(&self.telemetry_ms) {
            return err("telemetry_ms", "must be 1–1000 ms");
        }
        // Six queries in the history: each value refreshes every 6 × telemetry_ms.
        if self.tel_stale_ms < 3 * 6 * self.telemetry_ms as u64 {
            return err(
                "tel_stale_ms",
                "must be at least 3 telemetry refreshes (18 × telemetry_ms)",
            );
        }
        if !(1..=1000).contains(&self.reply_timeout_ms) {
            return err("reply_timeout_ms", "must be 1–1000 ms");
        }
        for (k, c) in [
            ("left_channel", self.left_channel),
            ("right_channel", self.right_channel),
        ] {
            if !(1..=2).contains(&c) {
                return err(k, "must be 1 or 2");
            }
        }
        if self.left_channel == self.right_channel {
            return err("right_channel", "must differ from left_channel");
        }
        if !(1..=65535).contains(&self.eppr) {
            return err("eppr", "must be 1–65535");
        }
        if !(self.rad_s_per_rpm.is_finite() && self.rad_s_per_rpm > 0.0) {
            return err("rad_s_per_rpm", "must be a positive number");
        }
        Ok(())
    }

    /// The driver configuration this section describes (validated before).
    pub fn driver_config(&self) -> rowpilot_roboteq::DriverConfig {
        use rowpilot_roboteq::{ChannelConfig, MotorScale};
        use std::time::Duration;
        let scale = |invert: bool| MotorScale {
            rad_s_per_rpm: self.rad_s_per_rpm,
            eppr: self.eppr,
            direction: if invert { -1 } else { 1 },
        };
        rowpilot_roboteq::DriverConfig {
            command_period: Duration::from_millis(self.command_period_ms),
            cmd_stale: Duration::from_millis(self.cmd_stale_ms),
            rwd_ms: self.rwd_ms,
            telemetry_ms: self.telemetry_ms,
            tel_stale: Duration::from_millis(self.tel_stale_ms),
            reply_timeout: Duration::from_millis(self.reply_timeout_ms),
            fid_prefix: self.fid_prefix.clone(),
            left: ChannelConfig {
                channel: self.left_channel,
                scale: scale(self.invert_left),
            },
            right: ChannelConfig {
                channel: self.right_channel,
                scale: scale(self.invert_right),
            },
            ..rowpilot_roboteq::DriverConfig::default()
        }
    }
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
        self.roboteq.check()?;
        if let Some(v) = &self.vision {
            let positive = |key: &str, x: Option<f64>, zero_ok: bool| match x {
                Some(x) if !(x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0))) => Err((
                    format!("vision.{key}"),
                    format!(
                        "must be a finite length in metres {} 0, got {x}",
                        if zero_ok { ">=" } else { ">" }
                    ),
                )),
                _ => Ok(()),
            };
            positive("row_spacing_m", v.row_spacing_m, true)?;
            positive("min_row_length_m", v.min_row_length_m, true)?;
        }
        Ok(())
    }
}

impl SystemConfig {
    /// Loads `path`, or the embedded default when `None`.
    pub fn load(path: Option<&std::path::Path>) -> Result<Self, rowpilot_config::ConfigError> {
        let mut cfg: SystemConfig = match path {
            Some(p) => rowpilot_config::load_validated(p)?,
            None => rowpilot_config::from_str_validated(
                DEFAULT_TOML,
                "<embedded sim-assets/config/rowpilot.toml>",
            )?,
        };
        if let Some(v) = cfg.vision.as_mut() {
            let file = path.unwrap_or(std::path::Path::new("<embedded>"));
            load_histogram(v, file, "vision.histogram")?;
        }
        Ok(cfg)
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

/// Reads `v.histogram` (relative to `config_file`'s folder) into `v.histogram_data`; errors name the
/// configuration file, the key and the histogram file.
pub fn load_histogram(
    v: &mut rowpilot_nodes::nodes::VisionConfig,
    config_file: &std::path::Path,
    key: &str,
) -> Result<(), rowpilot_config::ConfigError> {
    let Some(rel) = v.histogram.as_ref() else {
        return Ok(());
    };
    let path = match config_file.parent() {
        Some(dir) if rel.is_relative() => dir.join(rel),
        _ => rel.clone(),
    };
    let rejected = |message: String| rowpilot_config::ConfigError::Rejected {
        file: config_file.to_path_buf(),
        key: key.into(),
        message,
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| rejected(format!("cannot read {}: {e}", path.display())))?;
    let h = rowpilot_vision::histogram::HsHistogram::from_text(&text)
        .map_err(|e| rejected(format!("{}: {e}", path.display())))?;
    v.histogram_data = Some(h);
    Ok(())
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
        let e = rowpilot_config::from_str_validated::<SystemConfig>(
            "[roboteq]\nrwd_ms = 0\n",
            "x.toml",
        )
        .unwrap_err();
        assert_eq!(e.key(), Some("roboteq.rwd_ms"), "{e}");
        let e = rowpilot_config::from_str_validated::<SystemConfig>(
            "[roboteq]\nleft_channel = 2\n",
            "x.toml",
        )
        .unwrap_err();
        assert_eq!(e.key(), Some("roboteq.right_channel"), "{e}");
        assert_eq!(
            SystemConfig::default().roboteq.driver_config(),
            rowpilot_roboteq::DriverConfig::default()
        );
    }

    #[test]
    fn a_vision_histogram_is_loaded_relative_to_the_file_and_errors_name_the_key() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../sim-assets/vision/lab-tape.hist"
            ),
            dir.path().join("tape.hist"),
        )
        .unwrap();
        let cfg = dir.path().join("robot.toml");
        std::fs::write(
            &cfg,
            "[vision]\nhistogram = \"tape.hist\"\n[vision.vp]\nevidence = \"histogram\"\n",
        )
        .unwrap();
        let c = SystemConfig::load(Some(&cfg)).unwrap();
        let v = c.vision.unwrap();
        assert_eq!(v.vp.evidence, rowpilot_vision::plants::Evidence::Histogram);
        assert_eq!(v.histogram_data.unwrap().bins(), (30, 32));
        std::fs::write(&cfg, "[vision]\nhistogram = \"none.hist\"\n").unwrap();
        let e = SystemConfig::load(Some(&cfg)).unwrap_err();
        assert_eq!(e.key(), Some("vision.histogram"), "{e}");
        assert!(e.to_string().contains("none.hist"), "{e}");
        std::fs::write(dir.path().join("bad.hist"), "rowpilot-hs-histogram v9\n").unwrap();
        std::fs::write(&cfg, "[vision]\nhistogram = \"bad.hist\"\n").unwrap();
        let e = SystemConfig::load(Some(&cfg)).unwrap_err();
        assert!(
            e.to_string().contains("bad.hist") && e.to_string().contains("v9"),
            "{e}"
        );
        std::fs::write(&cfg, "[vision]\nrow_spacing_m = -0.2\n").unwrap();
        let e = SystemConfig::load(Some(&cfg)).unwrap_err();
        assert_eq!(e.key(), Some("vision.row_spacing_m"), "{e}");
    }

    #[test]
    fn regions_of_interest_are_read_and_bad_ones_name_their_key() {
        let c = rowpilot_config::from_str_validated::<SystemConfig>(
            "[vision]\nroi_widened = { x = [0.0, 1.0], y = [0.2, 1.0] }\n\
             [vision.vp]\nroi = { x = [0.3, 0.7], y = [0.4, 1.0] }\n",
            "x.toml",
        )
        .unwrap();
        let v = c.vision.unwrap();
        assert_eq!(
            v.vp.roi,
            rowpilot_vision::Roi::rect([0.3, 0.7], [0.4, 1.0]).unwrap()
        );
        assert_eq!(
            v.roi_widened,
            rowpilot_vision::Roi::rect([0.0, 1.0], [0.2, 1.0]).unwrap()
        );
        for (text, key) in [
            (
                "[vision.vp]\nroi = { x = [0.7, 0.3], y = [0.0, 1.0] }\n",
                "vision.vp.roi",
            ),
            (
                "[vision.thesis]\nroi = { x = [0.0, 1.2], y = [0.0, 1.0] }\n",
                "vision.thesis.roi",
            ),
            (
                "[vision]\nroi_widened = { x = [0.0, 1.0] }\n",
                "vision.roi_widened",
            ),
        ] {
            let e =
                rowpilot_config::from_str_validated::<SystemConfig>(text, "x.toml").unwrap_err();
            assert!(e.to_string().starts_with("x.toml:"), "{e}");
            assert_eq!(e.key(), Some(key), "{e}");
        }
    }
}
