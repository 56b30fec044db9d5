//! The controller's flag words, decoded bit by bit (roboteq.md §1.9).
//!
//! g/roboteq compared the whole fault word with single values, so combined faults went
//! unreported. Here every documented bit is a named flag, combinations are all reported, and
//! undocumented bits are kept in the raw word (never dropped).

macro_rules! flag_word {
    ($(#[$doc:meta])* $name:ident { $($(#[$fdoc:meta])* $flag:ident = $bit:literal, $label:literal;)* }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
        pub struct $name(pub u8);

        impl $name {
            $( $(#[$fdoc])* pub const $flag: u8 = $bit; )*
            /// Every documented bit with its label.
            pub const BITS: &'static [(u8, &'static str)] = &[ $( ($bit, $label) ),* ];
            /// All documented bits.
            pub const KNOWN: u8 = 0 $( | $bit )*;

            /// True if `bit` is set.
            pub const fn has(self, bit: u8) -> bool { self.0 & bit != 0 }
            /// Labels of the documented bits that are set.
            pub fn active(self) -> impl Iterator<Item = &'static str> {
                Self::BITS.iter().filter(move |(b, _)| self.0 & b != 0).map(|(_, l)| *l)
            }
            /// Bits that are set but not documented (kept, reported as such).
            pub const fn unknown(self) -> u8 { self.0 & !Self::KNOWN }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                let mut first = true;
                for l in self.active() {
                    if !first { f.write_str("|")?; }
                    f.write_str(l)?;
                    first = false;
                }
                if self.unknown() != 0 {
                    if !first { f.write_str("|")?; }
                    write!(f, "unknown 0x{:02x}", self.unknown())?;
                    first = false;
                }
                if first { f.write_str("none")?; }
                Ok(())
            }
        }
    };
}

flag_word! {
    /// `?FF`: fault flags.
    FaultFlags {
        /// Overheat.
        OVERHEAT = 0x01, "overheat";
        /// Overvoltage.
        OVERVOLTAGE = 0x02, "overvoltage";
        /// Undervoltage.
        UNDERVOLTAGE = 0x04, "undervoltage";
        /// Short circuit.
        SHORT_CIRCUIT = 0x08, "short circuit";
        /// Emergency stop (`!EX`).
        EMERGENCY_STOP = 0x10, "emergency stop";
        /// Brushless sensor fault (V1.8) / Sepex excitation fault (older firmware).
        SENSOR_FAULT = 0x20, "sensor/sepex fault";
        /// MOSFET failure.
        MOSFET_FAILURE = 0x40, "MOSFET failure";
        /// Default configuration loaded at startup.
        DEFAULT_CONFIG = 0x80, "default configuration loaded";
    }
}

flag_word! {
    /// `?FS`: status flags.
    StatusFlags {
        /// Serial mode.
        SERIAL_MODE = 0x01, "serial mode";
        /// Pulse mode.
        PULSE_MODE = 0x02, "pulse mode";
        /// Analog mode.
        ANALOG_MODE = 0x04, "analog mode";
        /// Power stage off.
        POWER_STAGE_OFF = 0x08, "power stage off";
        /// Stall detected.
        STALL = 0x10, "stall detected";
        /// At limit.
        AT_LIMIT = 0x20, "at limit";
        /// MicroBasic script running.
        SCRIPT_RUNNING = 0x80, "script running";
    }
}

flag_word! {
    /// `?FM cc`: per-motor runtime flags.
    MotorFlags {
        /// Amps limit active.
        AMPS_LIMIT = 0x01, "amps limit";
        /// Motor stalled.
        STALLED = 0x02, "stalled";
        /// Loop error detected.
        LOOP_ERROR = 0x04, "loop error";
        /// Safety stop active.
        SAFETY_STOP = 0x08, "safety stop";
        /// Forward limit triggered.
        FORWARD_LIMIT = 0x10, "forward limit";
        /// Reverse limit triggered.
        REVERSE_LIMIT = 0x20, "reverse limit";
        /// Amps trigger activated.
        AMPS_TRIGGER = 0x40, "amps trigger";
    }
}

impl FaultFlags {
    /// Faults that forbid motion (everything except "default configuration loaded").
    pub const fn blocks_motion(self) -> bool {
        self.0 & !Self::DEFAULT_CONFIG != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// R15: exhaustive over 0…255: the decode is bit-exact, unknown bits are preserved and
    /// combined faults are all reported.
    #[test]
    fn r15_flag_decoding_is_exhaustive_and_bit_exact() {
        for w in 0..=255u8 {
            let ff = FaultFlags(w);
            let n = ff.active().count();
            assert_eq!(n, w.count_ones() as usize, "FF {w:#x}");
            assert_eq!(ff.unknown(), 0);
            let fs = StatusFlags(w);
            assert_eq!(
                fs.active().count() + fs.unknown().count_ones() as usize,
                w.count_ones() as usize
            );
            assert_eq!(fs.unknown(), w & 0x40, "FS bit 0x40 is undocumented");
            let fm = MotorFlags(w);
            assert_eq!(fm.unknown(), w & 0x80);
            // Rebuilding the word from the reported bits gives the word back.
            let rebuilt = FaultFlags::BITS
                .iter()
                .filter(|(b, _)| ff.has(*b))
                .fold(0, |a, (b, _)| a | b);
            assert_eq!(rebuilt, w);
            let text = fs.to_string();
            if w & 0x40 != 0 {
                assert!(text.contains("unknown 0x40"), "{text}");
            }
        }
        assert_eq!(FaultFlags(0x18).to_string(), "short circuit|emergency stop");
        assert_eq!(FaultFlags(0).to_string(), "none");
        assert!(!FaultFlags(0x80).blocks_motion() && FaultFlags(0x90).blocks_motion());
    }
}
