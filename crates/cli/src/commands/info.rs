//! `meshgaze info`: what a mesh file holds and what loading found.

use anyhow::Result;

use crate::args::MeshArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Print the full report as JSON.
    #[arg(long)]
    json: bool,
}

/// What the AABB diagonal `d` (in file units) suggests about the file's units, for objects of
/// the size shown in VR (about 5 cm to 5 m), and the scene setting that says so (docs/formats.md).
pub fn units_hint(d: f64) -> String {
    let advice = if !(d.is_finite() && d > 0.0) {
        "the mesh has no extent".to_string()
    } else if d < 0.05 {
        "small for metres (normalized?): set mesh_size in the scene to the size it was shown at"
            .to_string()
    } else if d <= 5.0 {
        "likely metres, the scene's default; set mesh_size in the scene if it was shown at another size".to_string()
    } else if d < 50.0 {
        "likely centimetres; set mesh_scale = 0.01 or mesh_size in the scene".to_string()
    } else if d <= 5000.0 {
        "likely millimetres; set units = \"mm\" or mesh_size in the scene".to_string()
    } else {
        "too large for metres or millimetres: set mesh_size in the scene".to_string()
    };
    format!("diagonal {}: {advice}", meshgaze_render::short_number(d))
}

pub fn run(args: Args) -> Result<()> {
    let p = args.mesh.open()?;
    let r = &p.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
        return Ok(());
    }
    let t = &r.topology;
    println!("{}", args.mesh.mesh.display());
    println!("  format            {}", r.load.format);
    println!("  vertices          {}", r.load.vertices);
    println!(
        "  faces             {} (from {} polygons, {} triangulated)",
        r.load.faces, r.load.source_faces, r.load.polygons_triangulated
    );
    println!("  degenerate faces  {}", r.load.degenerate_faces);
    println!("  components        {}", t.components);
    println!(
        "  boundary edges    {} in {} loops",
        t.boundary_edges, t.boundary_loops
    );
    println!("  non-manifold edges {}", t.non_manifold_edges);
    println!("  isolated vertices {}", t.isolated_vertices);
    println!(
        "  faces flipped     {} ({} closed components turned outward, {} conflicts)",
        r.orientation.faces_flipped,
        r.orientation.components_turned_outward,
        r.orientation.orientation_conflicts
    );
    let (lo, hi) = p.mesh.aabb();
    let size = hi - lo;
    println!(
        "  AABB              {} x {} x {} (from [{}, {}, {}] to [{}, {}, {}])",
        size.x, size.y, size.z, lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
    );
    println!("  AABB diagonal     {}", r.aabb_diagonal);
    println!("  units             {}", units_hint(r.aabb_diagonal as f64));
    println!("  hash              {}", r.hash);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::units_hint;

    #[test]
    fn the_units_hint_follows_the_diagonal() {
        assert_eq!(
            units_hint(212.4),
            "diagonal 212.4: likely millimetres; set units = \"mm\" or mesh_size in the scene"
        );
        assert!(units_hint(0.8).contains("likely metres"));
        assert!(units_hint(21.0).contains("centimetres"));
        assert!(units_hint(0.001).contains("mesh_size"));
        assert!(units_hint(1e6).contains("too large"));
        assert!(units_hint(0.0).contains("no extent"));
    }
}
