//! `meshgaze info`: what a mesh file holds and what loading found.

use anyhow::Result;

use meshgaze_pipeline::inputs::units_hint;

use crate::args::MeshArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// Print the full report as JSON.
    #[arg(long)]
    json: bool,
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
