//! Enumerations carried as `u32` codes on the wire, with checked conversions.

macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident { $( $(#[$vmeta:meta])* $variant:ident = $code:literal => $label:literal ),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $code, )*
        }

        impl $name {
            /// Every variant.
            pub const ALL: &'static [$name] = &[ $( $name::$variant ),* ];
            /// The wire code.
            pub const fn code(self) -> u32 { self as u32 }
            /// The variant of a wire code; `None` for an unknown code.
            pub const fn from_code(code: u32) -> Option<Self> {
                match code { $( $code => Some($name::$variant), )* _ => None }
            }
            /// A short lower-case label.
            pub const fn label(self) -> &'static str {
                match self { $( $name::$variant => $label, )* }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result { f.write_str(self.label()) }
        }
    };
}

wire_enum! {
    /// Pixel layout of an image payload.
    ImageEncoding {
        /// 3 bytes per pixel, R G B.
        Rgb8 = 1 => "rgb8",
        /// 3 bytes per pixel, B G R.
        Bgr8 = 2 => "bgr8",
        /// 1 byte per pixel.
        Mono8 = 3 => "mono8",
        /// 4 bytes per 2 pixels, Y0 U Y1 V (V4L2 YUYV).
        Yuyv = 4 => "yuyv",
    }
}

impl ImageEncoding {
    /// Bytes per pixel (YUYV: 2 on average).
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            ImageEncoding::Rgb8 | ImageEncoding::Bgr8 => 3,
            ImageEncoding::Mono8 => 1,
            ImageEncoding::Yuyv => 2,
        }
    }
}

wire_enum! {
    /// Which row detector produced a [`RowPose`](crate::RowPose) (thesis 5.5).
    DetectionMethod {
        /// Hough → classes → middle class (thesis 5.5, Method 1).
        Method1 = 1 => "method1",
        /// Method 1 → band → least squares (thesis 5.5.1, Method 2).
        Method2 = 2 => "method2",
        /// rowpilot's own all-rows model.
        Ours = 3 => "ours",
        /// Simulator ground truth, for experiments.
        GroundTruth = 4 => "ground_truth",
    }
}

wire_enum! {
    /// The states of the navigation state machine (thesis Fig. 5.17) plus the two terminal ones.
    NavStateCode {
        /// State 1: stationary, searching for rows.
        Start = 1 => "start",
        /// State 2: following the row.
        FollowRow = 2 => "follow_row",
        /// State 3: turning in the headland.
        Turn = 3 => "turn",
        /// State 4: driving straight and detecting the new row.
        DetectNewRow = 4 => "detect_new_row",
        /// Every row done.
        Done = 5 => "done",
        /// Stopped: no rows found in time, e-stop, or a fault.
        Aborted = 6 => "aborted",
    }
}

wire_enum! {
    /// Why the state machine made its last transition.
    ReasonCode {
        /// No transition yet.
        None = 0 => "none",
        /// Rows detected while stationary.
        RowsFound = 1 => "rows_found",
        /// Nothing found in the normal field of view; it was widened.
        FovExpanded = 2 => "fov_expanded",
        /// Nothing found in the widened field of view before the timeout.
        SearchTimeout = 3 => "search_timeout",
        /// No valid row update for the end-of-row distance d_r.
        EndOfRow = 4 => "end_of_row",
        /// The 180° turn is complete.
        TurnComplete = 5 => "turn_complete",
        /// Enough detections of the new row.
        NewRowFound = 6 => "new_row_found",
        /// The configured number of rows is done.
        FieldComplete = 7 => "field_complete",
        /// Operator or safety stop.
        EStop = 8 => "estop",
        /// Perception or command stream went stale.
        Stale = 9 => "stale",
        /// No new row found within the allowed distance.
        NewRowTimeout = 10 => "new_row_timeout",
    }
}

wire_enum! {
    /// Direction of a headland turn.
    TurnDirection {
        /// Counter-clockwise.
        Left = 1 => "left",
        /// Clockwise.
        Right = 2 => "right",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_rejected() {
        for e in ImageEncoding::ALL {
            assert_eq!(ImageEncoding::from_code(e.code()), Some(*e));
        }
        for e in NavStateCode::ALL {
            assert_eq!(NavStateCode::from_code(e.code()), Some(*e));
        }
        for e in ReasonCode::ALL {
            assert_eq!(ReasonCode::from_code(e.code()), Some(*e));
        }
        for e in DetectionMethod::ALL {
            assert_eq!(DetectionMethod::from_code(e.code()), Some(*e));
        }
        assert_eq!(NavStateCode::from_code(0), None);
        assert_eq!(ImageEncoding::from_code(u32::MAX), None);
        assert_eq!(TurnDirection::from_code(3), None);
        assert_eq!(NavStateCode::FollowRow.to_string(), "follow_row");
    }
}
