//! The exact Fresnel equations of a smooth dielectric boundary, for unpolarised light: how
//! much of a ray is reflected and how much transmitted, with total internal reflection.

/// The refractive indices a material's `ior` may take: from air's own (1: no reflection)
/// to beyond diamond's 2.42 and the densest optical glasses.
pub const MIN_IOR: f64 = 1.0;
pub const MAX_IOR: f64 = 4.0;

/// The shares of a ray's power reflected and transmitted at a smooth boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fresnel {
    /// Reflectance: the mean of the s- and p-polarised reflectances.
    pub reflected: f64,
    /// Transmittance, from the transmission amplitudes (not `1 - reflected`): the power
    /// carried through, its beam's change of cross-section included.
    pub transmitted: f64,
    /// The cosine of the transmitted ray's angle to the normal (0 under total internal
    /// reflection).
    pub cos_t: f64,
}

/// The Fresnel shares of a ray meeting a boundary at `cos_i` (the cosine of its angle to the
/// normal on its own side, clamped to [0, 1]) passing into a medium `eta` times as dense as
/// its own (the ratio of refractive indices, transmitted over incident: 1.5 from air into
/// glass, 1 / 1.5 from glass into air). Past the critical angle, where sin_t would exceed 1,
/// everything is reflected.
pub fn fresnel_dielectric(cos_i: f64, eta: f64) -> Fresnel {
    let cos_i = if cos_i.is_nan() {
        0.0
    } else {
        cos_i.clamp(0.0, 1.0)
    };
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t.is_nan() || sin2_t >= 1.0 {
        return Fresnel {
            reflected: 1.0,
            transmitted: 0.0,
            cos_t: 0.0,
        };
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    // Amplitude coefficients (Born and Wolf), n1 = 1 and n2 = eta.
    let (s_den, p_den) = (cos_i + eta * cos_t, eta * cos_i + cos_t);
    if cos_i <= 0.0 || s_den <= 0.0 || p_den <= 0.0 {
        // Grazing incidence, exactly: nothing enters.
        return Fresnel {
            reflected: 1.0,
            transmitted: 0.0,
            cos_t,
        };
    }
    let r_s = (cos_i - eta * cos_t) / s_den;
    let r_p = (eta * cos_i - cos_t) / p_den;
    let t_s = 2.0 * cos_i / s_den;
    let t_p = 2.0 * cos_i / p_den;
    let beam = eta * cos_t / cos_i;
    Fresnel {
        reflected: 0.5 * (r_s * r_s + r_p * r_p),
        transmitted: 0.5 * beam * (t_s * t_s + t_p * t_p),
        cos_t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_reflects_the_textbook_share() {
        for n in [1.0, 1.33, 1.5, 2.42] {
            let f = fresnel_dielectric(1.0, n);
            let want = ((n - 1.0) / (n + 1.0)).powi(2);
            assert!((f.reflected - want).abs() < 1e-15, "{n}: {}", f.reflected);
            // The same from the dense side.
            let back = fresnel_dielectric(1.0, 1.0 / n);
            assert!(
                (back.reflected - want).abs() < 1e-15,
                "{n}: {}",
                back.reflected
            );
        }
    }

    #[test]
    fn reflected_and_transmitted_shares_sum_to_one() {
        for n in [1.1, 1.5, 2.42, 1.0 / 1.5, 1.0 / 2.42] {
            for k in 0..=1000 {
                let cos_i = k as f64 / 1000.0;
                let f = fresnel_dielectric(cos_i, n);
                assert!(
                    (f.reflected + f.transmitted - 1.0).abs() < 1e-12,
                    "eta {n}, cos {cos_i}: {f:?}"
                );
                assert!((0.0..=1.0).contains(&f.reflected), "eta {n}, cos {cos_i}");
            }
        }
    }

    #[test]
    fn total_internal_reflection_begins_at_the_critical_angle() {
        for n in [1.33, 1.5, 2.42] {
            let critical = (1.0f64 / n).asin();
            let at = |angle: f64| fresnel_dielectric(angle.cos(), 1.0 / n);
            // Just inside the critical angle some light leaves; just past it none does.
            let before = at(critical - 1e-7);
            let after = at(critical + 1e-7);
            assert!(
                before.transmitted > 0.0 && before.reflected < 1.0,
                "{n}: {before:?}"
            );
            assert_eq!((after.reflected, after.transmitted), (1.0, 0.0), "{n}");
            // From the thin side there is no critical angle.
            assert!(fresnel_dielectric(1e-6, n).transmitted > 0.0, "{n}");
        }
        // Grazing incidence reflects everything; NaN reads as grazing.
        assert_eq!(fresnel_dielectric(0.0, 1.5).reflected, 1.0);
        assert_eq!(fresnel_dielectric(f64::NAN, 1.5).reflected, 1.0);
    }
}
