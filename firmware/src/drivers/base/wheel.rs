//! Naming the four wheels: [`Wheel`], so a wheel outside 0..4 cannot be asked for.
//!
//! The order is the one every per-wheel array, the kinematics and the wire use: front-left,
//! front-right, back-left, back-right. youbot_driver's joint topology numbers the wheel
//! controllers this way in bus order (docs/youbot.md §1.1), and the kinematics use the same order
//! (docs/youbot.md §2).

/// One wheel of the youBot base. `Wheel::ALL` lists them in the wire order (FL, FR, BL, BR);
/// [`index`](Self::index) is the position in that order and in every `[T; WHEELS]` array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Wheel {
    /// Front left, index 0.
    FrontLeft = 0,
    /// Front right, index 1.
    FrontRight = 1,
    /// Back left, index 2.
    BackLeft = 2,
    /// Back right, index 3.
    BackRight = 3,
}

impl Wheel {
    /// Every wheel, in the wire order: the order of the process-data arrays of
    /// [`BaseLink::exchange`](super::BaseLink::exchange) and of the controllers on the bus.
    pub const ALL: [Wheel; 4] = [
        Wheel::FrontLeft,
        Wheel::FrontRight,
        Wheel::BackLeft,
        Wheel::BackRight,
    ];

    /// Position in [`Wheel::ALL`], 0..4: the index into a `[T; WHEELS]` array and the wheel
    /// number on the wire (capture files, the base socket).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The wheel at position `index` of [`Wheel::ALL`]; `None` for 4 and above (for numbers
    /// read from a file, a socket or a bus).
    pub const fn from_index(index: usize) -> Option<Wheel> {
        match index {
            0 => Some(Wheel::FrontLeft),
            1 => Some(Wheel::FrontRight),
            2 => Some(Wheel::BackLeft),
            3 => Some(Wheel::BackRight),
            _ => None,
        }
    }

    /// Lower-case, hyphenated name, e.g. `front-left` (what [`Display`](core::fmt::Display)
    /// writes).
    pub const fn name(self) -> &'static str {
        match self {
            Wheel::FrontLeft => "front-left",
            Wheel::FrontRight => "front-right",
            Wheel::BackLeft => "back-left",
            Wheel::BackRight => "back-right",
        }
    }

    /// This wheel's bit in a per-wheel mask such as
    /// [`BaseFault::CommutationTimeout`](super::BaseFault::CommutationTimeout)'s: bit
    /// [`index`](Self::index).
    pub const fn bit(self) -> u8 {
        1 << self.index()
    }
}

impl From<Wheel> for u8 {
    /// The wheel number on the wire, 0..4 (see [`Wheel::index`]).
    fn from(w: Wheel) -> u8 {
        w as u8
    }
}

impl core::fmt::Display for Wheel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_is_the_wire_order_and_index_its_position() {
        assert_eq!(
            Wheel::ALL,
            [
                Wheel::FrontLeft,
                Wheel::FrontRight,
                Wheel::BackLeft,
                Wheel::BackRight
            ]
        );
        for (i, w) in Wheel::ALL.into_iter().enumerate() {
            assert_eq!(w.index(), i);
            assert_eq!(usize::from(u8::from(w)), i);
            assert_eq!(w.bit(), 1 << i);
            assert_eq!(Wheel::from_index(i), Some(w));
        }
    }

    #[test]
    fn all_is_the_kinematics_order() {
        use crate::drivers::base::inverse_kinematics;
        use crate::geometry::BodyVelocity;
        // Forward: the left wheels turn backwards (docs/youbot.md §2, mirrored mounting).
        let fwd = inverse_kinematics(BodyVelocity::new(0.2, 0.0, 0.0));
        for w in Wheel::ALL {
            let left = matches!(w, Wheel::FrontLeft | Wheel::BackLeft);
            assert_eq!(fwd[w.index()] < 0.0, left, "{w} going forward");
        }
        // Sideways to the left: the front wheels turn forwards, the back ones backwards.
        let left = inverse_kinematics(BodyVelocity::new(0.0, 0.2, 0.0));
        for w in Wheel::ALL {
            let front = matches!(w, Wheel::FrontLeft | Wheel::FrontRight);
            assert_eq!(left[w.index()] > 0.0, front, "{w} going left");
        }
    }

    #[test]
    fn from_index_refuses_four_and_above() {
        for i in [4, 5, 255, 256, u32::MAX as usize, usize::MAX] {
            assert_eq!(Wheel::from_index(i), None, "{i}");
        }
    }

    #[test]
    fn display_names_the_wheel() {
        let names = Wheel::ALL.map(|w| format!("{w}"));
        assert_eq!(
            names,
            ["front-left", "front-right", "back-left", "back-right"]
        );
    }
}
