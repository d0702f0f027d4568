//! The sRGB transfer function: 8-bit grey or colour levels to linear light
//! (0..1) and back, for wherever light is averaged or compared (a pixel
//! integrating the light over its area, an edge's halfway point). Pure.

/// A level to linear light.
pub fn to_linear(v: u8) -> f64 {
    let c = f64::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light to the nearest level (clamped to 0..1 first).
pub fn from_linear(l: f64) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let c = if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (c * 255.0).round() as u8
}

/// Every level's linear light, for loops over pixels.
pub fn linear_table() -> [f64; 256] {
    std::array::from_fn(|v| to_linear(v as u8))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_survive_the_round_trip_and_half_the_light_is_188() {
        for v in 0..=255u8 {
            assert_eq!(from_linear(to_linear(v)), v);
        }
        assert_eq!(from_linear(0.5), 188);
        assert_eq!(from_linear(-1.0), 0);
        assert_eq!(from_linear(2.0), 255);
    }
}
