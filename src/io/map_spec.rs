//! The maps a scenario asks for at every snapshot (`outputs.maps`), or the command line.

use crate::problem::{Path, Problem, ordered};
use serde::{Deserialize, Serialize};

/// A map the scenario asks for at every snapshot (`outputs.maps`), or the command line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapSpec {
    pub field: FieldKind,
    /// `y = C1` of the horizontal cut.
    pub cut_y: Option<f64>,
    /// `x = C2` of the vertical cut.
    pub cut_x: Option<f64>,
    /// Pixels along the longer side.
    pub pixels: usize,
    pub colours: Colours,
    /// Also draw the particles as dots.
    pub particles: bool,
    /// `[x0, x1, y0, y1]` of the map (default: the periodic box, else the particles' extent)
    pub window: Option<[f64; 4]>,
    /// Window of the particle plot (default: the map's).
    pub particle_window: Option<[f64; 4]>,
    /// Top of the colour scale and of the cuts (default: the map's maximum); higher values
    /// saturate, so every snapshot of a run can share one scale.
    pub max: Option<f64>,
}

impl Default for MapSpec {
    fn default() -> Self {
        MapSpec {
            field: FieldKind::Density,
            cut_y: None,
            cut_x: None,
            pixels: 400,
            colours: Colours::Grey,
            particles: false,
            window: None,
            particle_window: None,
            max: None,
        }
    }
}

/// The quantity a map shows.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FieldKind {
    #[default]
    Density,
    Pressure,
    InternalEnergy,
    SpeedX,
    SpeedY,
}

impl FieldKind {
    pub fn parse(s: &str) -> Option<FieldKind> {
        Some(match s {
            "rho" | "density" => FieldKind::Density,
            "p" | "pressure" => FieldKind::Pressure,
            "u" | "e" | "energy" => FieldKind::InternalEnergy,
            "vx" => FieldKind::SpeedX,
            "vy" => FieldKind::SpeedY,
            _ => return None,
        })
    }

    pub fn label(self) -> &'static str {
        match self {
            FieldKind::Density => "rho",
            FieldKind::Pressure => "p",
            FieldKind::InternalEnergy => "u",
            FieldKind::SpeedX => "vx",
            FieldKind::SpeedY => "vy",
        }
    }
}

/// Colour scale of a map.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Colours {
    /// White = high, black = zero (the paper's figures).
    #[default]
    Grey,
    /// A perceptual blue-green-yellow scale.
    Viridis,
}

impl MapSpec {
    /// What is wrong with the map at `at`: a pixel count the renderer can draw, ordered
    /// windows.
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        if self.pixels == 0 || self.pixels > 8192 {
            out.push(Problem {
                path: at.field("pixels"),
                message: format!("pixels must be in 1..=8192, got {}", self.pixels),
            });
        }
        for (name, w) in [
            ("window", self.window),
            ("particle_window", self.particle_window),
        ] {
            if let Some([x0, x1, y0, y1]) = w {
                ordered(out, at.field(name), name, (x0, x1));
                ordered(out, at.field(name), name, (y0, y1));
            }
        }
    }
}
