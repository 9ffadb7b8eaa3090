//! Value parsers of the `simulate` and `demo` flags: numbers checked against the range their
//! help states when the command line is parsed, before any work, so that a bad value is
//! reported as `invalid value '15' for '--grid <GRID>': ...` (clap names the flag) instead of
//! failing minutes later with a library parameter's name.

/// The longest simulated run a duration flag takes, seconds (one day; the paper's trial is
/// 500 s, and a simulated second costs about a tenth of a wall second).
pub const MAX_SIMULATED_S: f64 = 86_400.0;

/// The most cells per side of the common map grid of `simulate weeds|workers` (kde2d's grid).
pub const MAX_GRID_CELLS: usize = 4096;

/// The fewest cells per side of that grid.
pub const MIN_GRID_CELLS: usize = 16;

/// The fewest stored observations Botev's kde2d takes (the maps of `simulate weeds|workers`).
pub const KDE2D_MIN_POINTS: usize = 20;

/// The largest storage quota a store takes (its indices are 31-bit).
pub const MAX_QUOTA: usize = (1 << 31) - 1;

/// The highest frame rate `--frame-rate` takes, Hz (pedestrian datasets are filmed at 2.5 to
/// 30 frames per second).
pub const MAX_FRAME_RATE_HZ: f64 = 1000.0;

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("{s:?} is not a number"))
}

fn integer(s: &str) -> Result<usize, String> {
    s.trim().parse::<usize>().map_err(|e| {
        if s.trim().starts_with('-') {
            format!("{s:?} is negative")
        } else {
            format!("{s:?} is not a whole number ({e})")
        }
    })
}

/// A finite number `> 0`.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a positive finite number, got {v}"))
    }
}

/// Two TF frame names, `PARENT,CHILD`.
pub fn frame_pair(s: &str) -> Result<(String, String), String> {
    match s.split_once(',') {
        Some((p, c)) if !p.trim().is_empty() && !c.trim().is_empty() && !c.contains(',') => {
            Ok((p.trim().to_owned(), c.trim().to_owned()))
        }
        _ => Err(format!(
            "{s:?}: expected two frame names, PARENT,CHILD (e.g. odom_combined,base_link)"
        )),
    }
}

/// A finite number `>= 0`.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("expected a finite number >= 0, got {v}"))
    }
}

/// A positive number of simulated seconds, at most [`MAX_SIMULATED_S`].
pub fn simulated_s(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if v <= MAX_SIMULATED_S {
        Ok(v)
    } else {
        Err(format!(
            "{} s is more than the {MAX_SIMULATED_S} s (one day) a simulated run may last",
            s.trim()
        ))
    }
}

/// A half-run length of `simulate shift` (`--change-s`: the run lasts about twice as long), at
/// most half of [`MAX_SIMULATED_S`].
pub fn half_run_s(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    let max = 0.5 * MAX_SIMULATED_S;
    if v <= max {
        Ok(v)
    } else {
        Err(format!(
            "{} s is more than {max} s (the run lasts twice as long, at most one day)",
            s.trim()
        ))
    }
}

/// A frame rate, Hz: positive, at most [`MAX_FRAME_RATE_HZ`].
pub fn frame_rate_hz(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if v <= MAX_FRAME_RATE_HZ {
        Ok(v)
    } else {
        Err(format!(
            "{} Hz is above {MAX_FRAME_RATE_HZ} Hz (pedestrian datasets are filmed at 2.5 to 30 frames per second)",
            s.trim()
        ))
    }
}

/// A fraction from 0 to 1 inclusive (a relative error: 1 is an error as large as the value).
pub fn fraction(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("expected a fraction from 0 to 1, got {}", s.trim()))
    }
}

/// A count of sightings, at least 1.
pub fn sightings(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(0) => Err(
            "0 sightings: a landmark is seen at least once before it enters the state (1 adds it at its first sighting)"
                .to_owned(),
        ),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{s:?} is not a whole number of sightings ({e})")),
    }
}

/// A fraction strictly between 0 and 1.
pub fn open_fraction(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!(
            "expected a fraction strictly between 0 and 1, got {v}"
        ))
    }
}

/// Cells per side of the common map grid: a power of two in
/// [`MIN_GRID_CELLS`]`..=`[`MAX_GRID_CELLS`].
pub fn grid_cells(s: &str) -> Result<usize, String> {
    let n = integer(s).map_err(|e| {
        format!("{e}: expected a power of two in {MIN_GRID_CELLS}..={MAX_GRID_CELLS}")
    })?;
    if n.is_power_of_two() && (MIN_GRID_CELLS..=MAX_GRID_CELLS).contains(&n) {
        Ok(n)
    } else {
        Err(format!(
            "{n} is not a power of two in {MIN_GRID_CELLS}..={MAX_GRID_CELLS}"
        ))
    }
}

/// A storage quota of a store whose map is Botev's kde2d: [`KDE2D_MIN_POINTS`]`..=`[`MAX_QUOTA`].
pub fn kde2d_quota(s: &str) -> Result<usize, String> {
    let c = integer(s)?;
    if c < KDE2D_MIN_POINTS {
        Err(format!(
            "{c} is too small: the quota must be at least {KDE2D_MIN_POINTS} (kde2d needs {KDE2D_MIN_POINTS} stored observations)"
        ))
    } else if c > MAX_QUOTA {
        Err(format!("{c} is more than the largest quota, {MAX_QUOTA}"))
    } else {
        Ok(c)
    }
}

/// A storage quota: `1..=`[`MAX_QUOTA`].
pub fn quota(s: &str) -> Result<usize, String> {
    let c = integer(s)?;
    if (1..=MAX_QUOTA).contains(&c) {
        Ok(c)
    } else {
        Err(format!("{c} is not a quota in 1..={MAX_QUOTA}"))
    }
}

/// A storage quota or `inf` (keep everything): `None` for `inf`. `flag` names the flag in
/// the error, for flags parsed after clap (`--looks-quota` is shared with `grovemap map`).
pub fn quota_or_inf(flag: &str, s: &str) -> Result<Option<usize>, String> {
    if s.trim().eq_ignore_ascii_case("inf") || s.trim().eq_ignore_ascii_case("unbounded") {
        return Ok(None);
    }
    let expected = format!("expected a whole number in 1..={MAX_QUOTA} or \"inf\"");
    match integer(s) {
        Ok(c) if (1..=MAX_QUOTA).contains(&c) => Ok(Some(c)),
        Ok(c) => Err(format!("{flag} {s:?}: {expected} ({c} is out of range)")),
        Err(e) => Err(format!("{flag} {s:?}: {expected} ({e})")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_pairs_are_two_names() {
        assert_eq!(
            frame_pair(" odom_combined , base_link"),
            Ok(("odom_combined".to_owned(), "base_link".to_owned()))
        );
        for bad in ["odom", "odom,", ",base_link", "a,b,c", ""] {
            assert!(frame_pair(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn grids_are_powers_of_two_in_the_stated_range() {
        assert_eq!(grid_cells("16"), Ok(16));
        assert_eq!(grid_cells("4096"), Ok(4096));
        for bad in ["0", "8", "15", "8192", "-1", "x"] {
            assert!(grid_cells(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn kde2d_quotas_start_at_twenty_and_do_not_go_through_floats() {
        assert!(kde2d_quota("19").unwrap_err().contains("at least 20"));
        assert_eq!(kde2d_quota("20"), Ok(20));
        let e = kde2d_quota("18446744073709551615").unwrap_err();
        assert!(e.contains("18446744073709551615"), "{e}");
    }

    #[test]
    fn looks_quotas_name_their_flag() {
        assert_eq!(quota_or_inf("--looks-quota", "inf"), Ok(None));
        assert_eq!(quota_or_inf("--looks-quota", "5"), Ok(Some(5)));
        for bad in ["0", "nan", "2147483648", "-3"] {
            let e = quota_or_inf("--looks-quota", bad).unwrap_err();
            assert!(e.starts_with("--looks-quota"), "{e}");
            assert!(!e.contains("--quota "), "{e}");
        }
    }

    #[test]
    fn durations_are_positive_and_bounded() {
        assert_eq!(simulated_s("0.05"), Ok(0.05));
        for bad in ["0", "-5", "nan", "inf", "1e308"] {
            assert!(simulated_s(bad).is_err(), "{bad}");
        }
        assert!(frame_rate_hz("1e9").is_err());
        assert_eq!(fraction("0"), Ok(0.0));
        assert_eq!(fraction("1"), Ok(1.0));
        for bad in ["-0.1", "1.5", "1e9", "nan", "inf"] {
            assert!(fraction(bad).is_err(), "{bad}");
        }
        assert!(sightings("0").unwrap_err().contains("at least once"));
        assert_eq!(sightings("3"), Ok(3));
        assert!(frame_rate_hz("nan").is_err());
        assert_eq!(frame_rate_hz("25"), Ok(25.0));
    }
}
