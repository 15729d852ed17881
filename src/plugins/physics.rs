//! The scenario's `physics` list: every optional physics a scenario can name, one line each in
//! the [`physics!`] invocation below. An entry is a variant holding the plug-in's own settings
//! (a type that is its [`Plugin`] and [`PhysicsSettings`]), e.g.
//! `physics: [Cooling(lambda: 2.0, u_min: 0.01)]`.

use super::Plugin;
use crate::dim::Vector;
use serde::{Deserialize, Serialize};

/// What the registry needs of a plug-in's settings besides being its plug-in.
pub trait PhysicsSettings {
    /// What is wrong with the settings: `(field, message)` pairs, none when they are sound.
    fn problems(&self) -> Vec<(&'static str, String)>;
}

macro_rules! physics {
    ($($variant:ident => $settings:ty),* $(,)?) => {
        /// One entry of the scenario's `physics` list.
        #[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
        pub enum Physics {
            $($variant($settings)),*
        }

        impl Physics {
            /// The entry's name as the scenario writes it.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Physics::$variant(_) => stringify!($variant)),*
                }
            }

            /// See [`PhysicsSettings::problems`].
            pub fn problems(&self) -> Vec<(&'static str, String)> {
                match self {
                    $(Physics::$variant(s) => s.problems()),*
                }
            }

            /// The plug-in for a run in dimension `V`.
            pub fn plugin<V: Vector>(&self) -> Box<dyn Plugin<V>> {
                match self {
                    $(Physics::$variant(s) => Box::new(s.clone())),*
                }
            }
        }
    };
}

physics! {
    Cooling => super::cooling::Cooling,
}
