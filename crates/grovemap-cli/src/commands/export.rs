//! `grovemap export`: a map file's density grid as a Nav2 mask, CSV or `.npy`.

use anyhow::{Result, bail};
use grovemap_io::{
    SpeedMaskParams, collision_probability_grid, load_map, write_grid_csv, write_grid_npy,
    write_nav2_speed_mask,
};

use grovemap::effort::Layer;

use super::grid;
use crate::cli::ExportArgs;

pub fn run(a: &ExportArgs) -> Result<()> {
    if a.nav2_mask.is_none() && a.csv.is_none() && a.npy.is_none() {
        bail!("nothing to export: give --nav2-mask DIR, --csv FILE and/or --npy FILE");
    }
    let map = load_map(&a.map)?;
    let (density, bw, source, unknown, layer) = grid::layer(&map, &a.grid)?;
    let spec = density.spec();
    println!(
        "grid ({} layer, {unknown} cells unknown): {} x {} cells of {} m from ({:.3}, {:.3}); bandwidth hx = {:.3} m, hy = {:.3} m ({source})",
        layer.name(),
        spec.width(),
        spec.height(),
        spec.resolution_m(),
        spec.origin().x,
        spec.origin().y,
        bw.hx(),
        bw.hy()
    );
    if let Some(path) = &a.csv {
        write_grid_csv(path, &density)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &a.npy {
        write_grid_npy(path, &density)?;
        println!("wrote {}", path.display());
    }
    if let Some(dir) = &a.nav2_mask {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
        // The hits layer is a density: its collision probability is the mass in a robot-sized
        // square. The presence layer is already the probability that a look finds an object;
        // its unknown cells (NaN) are written as unknown (255, -1 in the OccupancyGrid).
        let p = match layer {
            Layer::Hits => collision_probability_grid(&density, a.robot_side)?,
            Layer::Presence => density.clone(),
            other => bail!(
                "--nav2-mask takes --layer hits or presence, not {} (export it with --csv or --npy)",
                other.name()
            ),
        };
        let files = write_nav2_speed_mask(
            dir,
            &a.mask_name,
            &p,
            SpeedMaskParams {
                k: a.k,
                p_min: a.p_min,
            },
        )?;
        println!(
            "wrote the Nav2 speed mask {} and {} (limits 100 / (1 + {} sqrt(p)), p over a {} m square; 0 = no limit below p = {})",
            files.pgm.display(),
            files.yaml.display(),
            a.k,
            a.robot_side,
            a.p_min
        );
    }
    Ok(())
}
