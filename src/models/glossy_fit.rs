//! The widening correction of the physical glossy coat form
//! (`glossy_coat.rs`), fitted to the random walk: g[roughness node][cos node]
//! multiplies the first-order widening so that the lobe value (mean f·cos
//! over a 5° cap at the mirror direction) of a coat of that roughness over a
//! white mirror equals the walk's (576 cap points × 64 walks). Regenerate with
//! `cargo run --release --example glossy_fit > src/models/glossy_fit.rs`.

/// GGX coats (η 1.5), rows: α_c [0.05, 0.1, 0.2, 0.3, 0.45, 0.6]; columns: cos θ 0.1 + 0.18 j.
pub const GGX: [[f32; 6]; 6] = [
    [1.8991, 1.5388, 1.4614, 1.3167, 1.1532, 1.0515],
    [1.6338, 1.4342, 1.4035, 1.2971, 1.1722, 1.0455],
    [1.2072, 1.2144, 1.2365, 1.2188, 1.1412, 1.0340],
    [0.9127, 1.0080, 1.0701, 1.1045, 1.0682, 1.0037],
    [0.6547, 0.7581, 0.8439, 0.9141, 0.9434, 0.9214],
    [0.4965, 0.5817, 0.6694, 0.7466, 0.8122, 0.8242],
];
/// Beckmann coats (η 1.5), rows: α_c [0.05, 0.1, 0.2, 0.3, 0.45, 0.6]; columns: cos θ 0.1 + 0.18 j.
pub const BECKMANN: [[f32; 6]; 6] = [
    [1.1794, 1.1181, 1.0407, 0.7450, 0.7450, 0.7450],
    [1.0558, 1.1077, 1.1713, 1.1046, 0.9686, 0.8091],
    [0.8310, 0.9699, 1.1114, 1.1627, 1.1477, 1.0719],
    [0.6758, 0.8271, 0.9843, 1.0969, 1.1437, 1.1340],
    [0.4955, 0.6295, 0.7790, 0.9382, 1.0538, 1.1313],
    [0.3743, 0.4837, 0.6114, 0.7654, 0.9216, 1.0576],
];
