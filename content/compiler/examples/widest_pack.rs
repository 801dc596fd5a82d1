//! Writes the widest pack within the format's rules (every splat as large
//! as a reader accepts, FORMAT.md "Reach") from a pack, signed by a key
//! file: the worst case a museum's own key could sign, for measuring what
//! the player does with it.
//!
//! `cargo run -p lianpu-content --example widest_pack -- IN.lpk OUT.lpk KEY`

use anyhow::{Context, Result};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output, key] = args.as_slice() else {
        anyhow::bail!("usage: widest_pack IN.lpk OUT.lpk SECRET_KEY_FILE");
    };
    let pack = std::fs::read(input).with_context(|| format!("reading {input}"))?;
    let key_text = std::fs::read_to_string(key).with_context(|| format!("reading {key}"))?;
    let key = lianpu_content::signing::SecretKey::from_text(&key_text, None)?;
    let wide =
        lianpu_content::stress::widest_pack(&pack, Some(&key)).map_err(anyhow::Error::msg)?;
    std::fs::write(output, &wide).with_context(|| format!("writing {output}"))?;
    let summary = lianpu_content::inspect::summarise(&wide)?;
    for c in &summary.characters {
        println!(
            "{}: samples up to {:.2} times their spacing, regions {:.1} discs, inner {:.3}",
            c.id, c.leaf_reach, c.area_reach, c.inner_reach
        );
    }
    Ok(())
}
