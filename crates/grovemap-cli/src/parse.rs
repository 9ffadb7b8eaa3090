//! Parsing of argument values into validated library types.

use anyhow::{Context as _, Result, bail};
use grovemap::{Bandwidth, BandwidthChoice, BandwidthRule, ObservationStore, Point2, Quota, Rect};

use grovemap::effort::{Layer, LookConfig, LookSampler, Looks, PresenceParams};

use crate::cli::{LayerArgs, LooksArgs, StoreArgs};

/// `"inf"` or a quota in `1..=2^31 - 1`, the value of `flag`.
pub fn quota(flag: &str, s: &str) -> Result<Quota> {
    match crate::flags::quota_or_inf(flag, s) {
        Ok(Some(c)) => Ok(Quota::Bounded(c)),
        Ok(None) => Ok(Quota::Unbounded),
        Err(e) => bail!(e),
    }
}

/// A store from the shared store arguments.
pub fn store(args: &StoreArgs, cell_m: f64) -> Result<ObservationStore> {
    let b = ObservationStore::builder().with_quota(quota("--quota", &args.quota)?);
    let b = match args.half_life_s {
        Some(h) => b.half_life(h),
        None => b.alpha(args.alpha),
    };
    b.seed(args.seed)
        .cell_size(cell_m)
        .build()
        .context("invalid store settings")
}

/// The store of looks `--no-looks` / `--looks-quota` / `--looks-per-m` ask for (`None` with
/// `--no-looks`), its store and sampler seeded from the hits store's seed (`seed + 1`,
/// `seed + 2`), with the hits store's forgetting (`--alpha` or `--half-life-s`: presence is a
/// ratio of the two stores' densities, so both must forget on the same time scale) and cell
/// size.
pub fn looks(
    args: &LooksArgs,
    store: &StoreArgs,
    cell_m: f64,
    scan_period_s: f64,
) -> Result<Option<Looks>> {
    if args.no_looks {
        return Ok(None);
    }
    let config = LookConfig::new(args.looks_per_m, scan_period_s)
        .context("--looks-per-m / --scan-period")?;
    let b = ObservationStore::builder().with_quota(quota("--looks-quota", &args.looks_quota)?);
    let b = match store.half_life_s {
        Some(h) => b.half_life(h),
        None => b.alpha(store.alpha),
    };
    let s = b
        .seed(store.seed.wrapping_add(1))
        .cell_size(cell_m)
        .build()
        .context("invalid settings of the store of looks")?;
    Ok(Some(Looks::new(
        s,
        LookSampler::new(config, store.seed.wrapping_add(2)),
    )))
}

/// The layer and presence parameters of `--layer`, `--look-length`, `--min-looks`.
pub fn layer(args: &LayerArgs) -> Result<(Layer, PresenceParams)> {
    // The library's own parse error describes a numeric parameter; the user gave a name.
    let Ok(layer) = args.layer.parse::<Layer>() else {
        bail!(
            "--layer {:?} is not a layer: expected hits, effort, presence or confidence",
            args.layer
        );
    };
    let params = PresenceParams::new(args.look_length, args.min_looks)
        .context("--look-length / --min-looks")?;
    Ok((layer, params))
}

/// Comma-separated finite numbers, exactly `n` of them.
pub fn numbers(s: &str, n: usize, what: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|f| f.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what} {s:?}: expected {n} comma-separated numbers"))?;
    if v.len() != n {
        bail!(
            "{what} {s:?}: expected {n} comma-separated numbers, found {}",
            v.len()
        );
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        bail!("{what} {s:?}: {bad} is not a finite number");
    }
    Ok(v)
}

/// `"scott"`, `"silverman"` or `"HX,HY"`.
pub fn bandwidth(s: &str) -> Result<BandwidthChoice> {
    match s.to_ascii_lowercase().as_str() {
        "scott" => Ok(BandwidthChoice::Rule(BandwidthRule::Scott)),
        "silverman" => Ok(BandwidthChoice::Rule(BandwidthRule::Silverman)),
        _ => {
            let v = numbers(s, 2, "--bandwidth")
                .context("expected \"scott\", \"silverman\" or \"HX,HY\"")?;
            Ok(BandwidthChoice::Fixed(
                Bandwidth::new(v[0], v[1]).with_context(|| format!("--bandwidth {s:?}"))?,
            ))
        }
    }
}

/// `"X,Y"`.
pub fn point(s: &str) -> Result<Point2> {
    let v = numbers(s, 2, "--at")?;
    Ok(Point2::new(v[0], v[1]))
}

/// `"X0,Y0,X1,Y1"`, of any flag: the messages quote the value, the caller names the flag
/// (clap does for the flags checked with [`rect_arg`] or [`window_arg`]).
pub fn rect(s: &str) -> Result<Rect> {
    let v = numbers(s, 4, "rectangle")?;
    // Corners in order, as documented: a reversed pair is more likely a mistake (swapped
    // values, a wrong sign) than a request for the same box.
    if v[0] > v[2] || v[1] > v[3] {
        bail!(
            "rectangle {s:?}: the corners are X0,Y0,X1,Y1 with X0 <= X1 and Y0 <= Y1 ({})",
            if v[0] > v[2] {
                format!("X0 {} > X1 {}", v[0], v[2])
            } else {
                format!("Y0 {} > Y1 {}", v[1], v[3])
            }
        );
    }
    Rect::new(Point2::new(v[0], v[1]), Point2::new(v[2], v[3]))
        .with_context(|| format!("rectangle {s:?}"))
}

/// Clap's check of a rectangle flag (`--rect`): four finite numbers, `X0 <= X1`, `Y0 <= Y1`.
/// Clap names the flag in the message.
pub fn rect_arg(s: &str) -> Result<String, String> {
    rect(s).map(|_| s.to_owned()).map_err(|e| format!("{e:#}"))
}

/// Clap's check of a window flag (`--extent`, `--zoom`, `--grid` of `map`): a rectangle
/// whose width and height are both positive (an empty window has nothing to draw or cover).
pub fn window_arg(s: &str) -> Result<String, String> {
    let r = rect(s).map_err(|e| format!("{e:#}"))?;
    let (w, h) = (r.max().x - r.min().x, r.max().y - r.min().y);
    if !(w > 0.0 && h > 0.0) {
        return Err(format!(
            "rectangle {s:?} is an empty window ({w} m x {h} m): X0 < X1 and Y0 < Y1 are needed"
        ));
    }
    Ok(s.to_owned())
}

/// Clap's reading of a single-file output: `-` is standard output (written as
/// `/dev/stdout`, so the report moves to standard error, see
/// [`crate::console::report_to_stderr_if_an_output_is_stdout`]); an empty path is refused.
pub fn output_file(s: &str) -> Result<std::path::PathBuf, String> {
    match s {
        "" => Err("an empty path names no file".to_owned()),
        "-" => Ok(std::path::PathBuf::from("/dev/stdout")),
        _ => Ok(std::path::PathBuf::from(s)),
    }
}

/// Clap's check of a number that must be positive and finite.
pub fn positive(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!("{s:?} must be a positive finite number"))
    }
}

/// Clap's check of a number that must be finite and not negative.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("{s:?} must be a finite number >= 0"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_validated() {
        assert_eq!(quota("--quota", " 12 ").ok(), Some(Quota::Bounded(12)));
        assert_eq!(quota("--quota", "inf").ok(), Some(Quota::Unbounded));
        for bad in ["0", "-3", "x", "4294967295"] {
            let msg = format!("{:#}", quota("--looks-quota", bad).unwrap_err());
            assert!(msg.starts_with("--looks-quota"), "{bad}: {msg}");
        }
        assert!(bandwidth("0.3,0.2").is_ok());
        assert!(bandwidth("0.3").is_err());
        assert!(bandwidth("0,0.2").is_err());
        assert!(point("1,nan").is_err());
        assert!(rect("0,0,1").is_err());
        let msg = format!("{:#}", point("1,x").unwrap_err());
        assert!(msg.contains("--at"), "{msg}");
    }

    #[test]
    fn issue_12_and_13_windows_and_layers_are_checked_without_naming_another_flag() {
        let msg = window_arg("nan,0,1,1").unwrap_err();
        assert!(msg.contains("NaN is not a finite number"), "{msg}");
        assert!(!msg.contains("--rect"), "{msg}");
        assert!(window_arg("0,0,0,0").unwrap_err().contains("empty window"));
        assert!(window_arg("0,0,1,0").is_err());
        assert!(window_arg("0,0,1,1").is_ok());
        assert!(rect_arg("0,0,0,0").is_ok());
        let args = LayerArgs {
            layer: "bogus".to_owned(),
            look_length: 0.3,
            min_looks: 5.0,
        };
        let msg = format!("{:#}", layer(&args).unwrap_err());
        assert!(msg.contains("\"bogus\" is not a layer"), "{msg}");
        assert!(!msg.contains("NaN"), "{msg}");
        assert!(positive("0").is_err() && positive("nan").is_err() && positive("-1").is_err());
        assert_eq!(positive("2.5"), Ok(2.5));
        assert!(non_negative("-1").is_err() && non_negative("inf").is_err());
        assert_eq!(non_negative("0"), Ok(0.0));
    }
}

/// `--grid`: `"off"`, `"auto"` or `"ROW,TREE"` (positive spacings in metres).
pub fn grid_fit(s: &str) -> Result<grovemap::slam::GridFit> {
    use grovemap::slam::GridFit;
    let t = s.trim();
    if t.eq_ignore_ascii_case("off") {
        return Ok(GridFit::Off);
    }
    if t.eq_ignore_ascii_case("auto") {
        return Ok(GridFit::Auto);
    }
    let Some((r, tr)) = t.split_once(',') else {
        bail!("--grid {s:?}: expected \"off\", \"auto\" or ROW,TREE spacings in metres (e.g. 6,4)");
    };
    let num = |v: &str, what: &str| -> Result<f64> {
        let x: f64 = v
            .trim()
            .parse()
            .with_context(|| format!("--grid {s:?}: the {what} spacing {v:?} is not a number"))?;
        anyhow::ensure!(
            x.is_finite() && x > 0.0,
            "--grid {s:?}: the {what} spacing must be a positive number of metres"
        );
        Ok(x)
    };
    Ok(GridFit::Spacing {
        row_m: num(r, "row")?,
        tree_m: num(tr, "tree")?,
    })
}

#[cfg(test)]
mod grid_tests {
    use super::*;
    use grovemap::slam::GridFit;

    #[test]
    fn grid_values_parse_and_bad_ones_are_named() {
        assert_eq!(grid_fit("off").unwrap(), GridFit::Off);
        assert_eq!(grid_fit("AUTO").unwrap(), GridFit::Auto);
        assert_eq!(
            grid_fit("6, 4").unwrap(),
            GridFit::Spacing {
                row_m: 6.0,
                tree_m: 4.0
            }
        );
        assert!(format!("{:#}", grid_fit("6").unwrap_err()).contains("ROW,TREE"));
        assert!(format!("{:#}", grid_fit("6,-4").unwrap_err()).contains("tree spacing"));
        assert!(format!("{:#}", grid_fit("x,4").unwrap_err()).contains("row spacing"));
    }
}
