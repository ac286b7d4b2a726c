//! The one macro the wire enums share.

/// Declares a `Copy` enum for a wire byte whose unknown values are kept, as smoltcp's
/// `enum_with_unknown!` does: `From<u8>` never fails (anything unlisted becomes `Unknown(b)`) and
/// `From<Enum> for u8` gives every value back, so a byte round-trips whatever it is.
macro_rules! enum_with_unknown {
    (
        $(#[$attr:meta])*
        pub enum $name:ident {
            $( $(#[$doc:meta])* $variant:ident = $value:expr, )+
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $( $(#[$doc])* $variant, )+
            /// Any other byte, kept as received.
            Unknown(u8),
        }

        impl From<u8> for $name {
            fn from(b: u8) -> Self {
                match b {
                    $( $value => Self::$variant, )+
                    other => Self::Unknown(other),
                }
            }
        }

        impl From<$name> for u8 {
            fn from(v: $name) -> u8 {
                match v {
                    $( $name::$variant => $value, )+
                    $name::Unknown(b) => b,
                }
            }
        }
    };
}
