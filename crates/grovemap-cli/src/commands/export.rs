//! `grovemap export`: a map file's density grid as a Nav2 mask, CSV or `.npy`.

use anyhow::{Result, bail};
use grovemap_io::{
    SpeedMaskParams, collision_probability_grid, load_map, write_grid_csv, write_grid_npy,
    write_nav2_speed_mask,
};

use super::grid;
use crate::cli::ExportArgs;

pub fn run(a: &ExportArgs) -> Result<()> {
    if a.nav2_mask.is_none() && a.csv.is_none() && a.npy.is_none() {
        bail!("nothing to export: give --nav2-mask DIR, --csv FILE and/or --npy FILE");
    }
    let map = load_map(&a.map)?;
    let (density, bw, source) = grid::density(&map, &a.grid)?;
    let spec = density.spec();
    println!(
        "grid: {} x {} cells of {} m from ({:.3}, {:.3}); bandwidth hx = {:.3} m, hy = {:.3} m ({source})",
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
        let p = collision_probability_grid(&density, a.robot_side)?;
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
            "wrote the Nav2 speed mask {:?} (limits 100 / (1 + {} sqrt(p)), p over a {} m square; 0 = no limit below p = {})",
            files, a.k, a.robot_side, a.p_min
        );
    }
    Ok(())
}
