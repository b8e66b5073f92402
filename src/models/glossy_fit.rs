//! The widening correction of the physical glossy coat form
//! (`glossy_coat.rs`), fitted to the random walk: g[roughness node][cos node]
//! multiplies the first-order widening so that the lobe value (mean f·cos
//! over a 5° cap at the mirror direction) of a coat of that roughness over a
//! white mirror equals the walk's (576 cap points × 64 walks). Regenerate with
//! `cargo run --release --example glossy_fit > src/models/glossy_fit.rs`.

/// GGX coats (η 1.5), rows: α_c [0.05, 0.1, 0.2, 0.3, 0.45, 0.6]; columns: cos θ 0.1 + 0.18 j.
pub const GGX: [[f32; 6]; 6] = [
    [1.6293, 1.3645, 1.3362, 1.2411, 1.1164, 1.0477],
    [1.4008, 1.2713, 1.2840, 1.2231, 1.1386, 1.0449],
    [1.0349, 1.0758, 1.1314, 1.1497, 1.1086, 1.0339],
    [0.7825, 0.8927, 0.9791, 1.0423, 1.0380, 1.0036],
    [0.5615, 0.6713, 0.7720, 0.8626, 0.9170, 0.9215],
    [0.4259, 0.5152, 0.6123, 0.7045, 0.7895, 0.8245],
];
/// Beckmann coats (η 1.5), rows: α_c [0.05, 0.1, 0.2, 0.3, 0.45, 0.6]; columns: cos θ 0.1 + 0.18 j.
pub const BECKMANN: [[f32; 6]; 6] = [
    [1.1794, 1.1182, 1.0405, 0.7460, 0.7460, 0.7460],
    [1.0558, 1.1077, 1.1712, 1.1046, 0.9687, 0.8090],
    [0.8310, 0.9699, 1.1114, 1.1627, 1.1477, 1.0723],
    [0.6758, 0.8271, 0.9843, 1.0969, 1.1437, 1.1339],
    [0.4956, 0.6295, 0.7790, 0.9382, 1.0538, 1.1313],
    [0.3743, 0.4837, 0.6114, 0.7654, 0.9216, 1.0576],
];
