"""Per-query checks of lamina's plugins in Mitsuba's LLVM variants
(crates/tools/tests/llvm.rs runs this with the plugin folder as argv[1] and
a JSON list of the harness's plugin table as argv[2]).

1. lambert equals diffuse to 1e-6 and torrancesparrow equals roughconductor
   to 1e-4 (relative, with the floor of tests/builtin.rs: 1e-3 of the
   largest channel), as in the scalar variants: eval, pdf, eval_pdf, and the
   samples' direction, pdf, weight, type and eta.
2. Every plugin of the harness's table gives in llvm_ad_rgb what it gives in
   scalar_rgb to 1e-5 relative: the same Rust code behind both, so only the
   float inputs' path differs (the residual allowed is rounding in Mitsuba's
   own texture and frame code between the variants).
Queries are whole arrays of directions: one packet call per SIMD packet.
(tests/llvm/nested.py imports the helpers above main().)
"""
import json
import math
import sys

import drjit as dr
import mitsuba as mi

plugins, table_path = sys.argv[1], sys.argv[2]
TABLE = json.load(open(table_path))
WAVELENGTHS = [420.0, 515.0, 600.0, 690.0]


def direction(t, p):
    t, p = math.radians(t), math.radians(p)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


GRID = [direction(t, p) for t in [0, 10, 30, 45, 60, 75, 85] for p in [0, 40, 135, 210, 300]]
GRID += [direction(120, 30), direction(95, 200)]
PAIRS = [(wi, wo) for wi in GRID for wo in GRID]
SAMPLES = [(wi, (i + 0.5) / 16, (i + 0.37) / 16, ((i * 7) % 16) / 16 + 0.03) for wi in GRID for i in range(16)]


def load(variant, xml):
    mi.set_variant(variant)
    mi.file_resolver().append(plugins)
    if "version=" not in xml.split(">")[0]:
        xml = xml.replace("<bsdf ", '<bsdf version="3.0.0" ', 1)
    return mi.load_string(xml)


def interaction(variant, wis):
    mi.set_variant(variant)
    n = len(wis)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.t = 1.0
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    # uv varies so that textures are looked up at different points
    si.uv = mi.Point2f([(0.13 + 0.071 * k) % 1 for k in range(n)], [(0.29 + 0.113 * k) % 1 for k in range(n)])
    si.wi = mi.Vector3f([w[0] for w in wis], [w[1] for w in wis], [w[2] for w in wis])
    if "spectral" in variant:
        si.wavelengths = mi.Spectrum([[w] * n for w in WAVELENGTHS])
    return si


def vec(ws):
    return mi.Vector3f([w[0] for w in ws], [w[1] for w in ws], [w[2] for w in ws])


def lst(x, n):
    """An array as a list of n values (a literal of width 1 broadcast)."""
    v = list(x)
    return v * n if len(v) == 1 else v


def channels(x, n):
    """A spectrum array as a list of n lists (one per query)."""
    rows = [lst(x[c], n) for c in range(len(x))]
    return [[rows[c][k] for c in range(len(rows))] for k in range(n)]


def scalar_si(variant, wi, k):
    si = mi.SurfaceInteraction3f()
    si.t = 1.0
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.uv = mi.Point2f((0.13 + 0.071 * k) % 1, (0.29 + 0.113 * k) % 1)
    si.wi = mi.Vector3f(*wi)
    if "spectral" in variant:
        si.wavelengths = mi.Spectrum(WAVELENGTHS)
    return si


def context(sel):
    """The BSDFContext of the current variant: default, or (type_mask,
    component[, importance]) selecting lobes (and the transport mode)."""
    if sel is None:
        return mi.BSDFContext()
    mode = mi.TransportMode.Importance if len(sel) > 2 and sel[2] else mi.TransportMode.Radiance
    return mi.BSDFContext(mode, sel[0], sel[1])


def scalar_queries(variant, bsdf, sel=None):
    """queries() one call at a time (the scalar variants)."""
    mi.set_variant(variant)
    ctx = context(sel)
    r = {k: [] for k in ["eval", "pdf", "eval_pdf", "eval_pdf.pdf", "wo", "spdf", "weight", "type", "comp", "eta"]}
    for k, (wi, wo) in enumerate(PAIRS):
        si = scalar_si(variant, wi, k)
        r["eval"].append(list(bsdf.eval(ctx, si, mi.Vector3f(*wo))))
        r["pdf"].append(bsdf.pdf(ctx, si, mi.Vector3f(*wo)))
        v, p = bsdf.eval_pdf(ctx, si, mi.Vector3f(*wo))
        r["eval_pdf"].append(list(v))
        r["eval_pdf.pdf"].append(p)
    for k, (wi, u1, ux, uy) in enumerate(SAMPLES):
        bs, w = bsdf.sample(ctx, scalar_si(variant, wi, k), u1, mi.Point2f(ux, uy))
        r["wo"].append(list(bs.wo))
        r["spdf"].append(bs.pdf)
        r["weight"].append(list(w))
        r["type"].append(bs.sampled_type)
        r["comp"].append(bs.sampled_component)
        r["eta"].append(bs.eta)
    return r


def queries(variant, bsdf, sel=None):
    """eval, pdf, eval_pdf over PAIRS and sample over SAMPLES, as plain lists
    (`sel`: see context())."""
    if variant.startswith("scalar"):
        return scalar_queries(variant, bsdf, sel)
    mi.set_variant(variant)
    ctx = context(sel)
    n = len(PAIRS)
    si = interaction(variant, [p[0] for p in PAIRS])
    wo = vec([p[1] for p in PAIRS])
    e = bsdf.eval(ctx, si, wo)
    p = bsdf.pdf(ctx, si, wo)
    v, pp = bsdf.eval_pdf(ctx, si, wo)
    m = len(SAMPLES)
    si2 = interaction(variant, [s[0] for s in SAMPLES])
    bs, w = bsdf.sample(ctx, si2, mi.Float([s[1] for s in SAMPLES]),
                        mi.Point2f([s[2] for s in SAMPLES], [s[3] for s in SAMPLES]))
    return {
        "eval": channels(e, n), "pdf": lst(p, n), "eval_pdf": channels(v, n), "eval_pdf.pdf": lst(pp, n),
        "wo": channels(bs.wo, m), "spdf": lst(bs.pdf, m), "weight": channels(w, m),
        "type": lst(bs.sampled_type, m), "comp": lst(bs.sampled_component, m), "eta": lst(bs.eta, m),
    }


def at(variant, bsdf, wis, wos, sel=None):
    """eval (channels) and pdf of bsdf at the pairs (wis[k], wos[k])."""
    mi.set_variant(variant)
    if variant.startswith("scalar"):
        ctx = context(sel)
        out = [bsdf.eval_pdf(ctx, scalar_si(variant, wi, k), mi.Vector3f(*wo)) for k, (wi, wo) in enumerate(zip(wis, wos))]
        return [list(v) for v, _ in out], [p for _, p in out]
    ctx = context(sel)
    si = interaction(variant, wis)
    v, p = bsdf.eval_pdf(ctx, si, vec(wos))
    return channels(v, len(wis)), lst(p, len(wis))


def rel(a, b, floor):
    return abs(a - b) / max(abs(b), floor)


def compare(a, b, tol, what, b_at):
    """Worst relative difference of two query sets; raises beyond tol.
    A sample's pdf and weight are compared with b's pdf and eval / pdf at
    a's direction (as tests/builtin.rs does): near grazing a lobe's value is
    ill-conditioned in wo, and the variants' sin/cos differ in the last bits
    (so the directions do, by ~1e-6), while the distance of the directions
    checks the mapping u -> wo itself. Without b_at (the same plugin on
    both sides) the sample records are compared as they are."""
    bv, bp = b_at([s[0] for s in SAMPLES], a["wo"]) if b_at else (None, None)
    worst = 0.0
    for k in range(len(PAIRS)):
        floor = 1e-3 * max(max(b["eval_pdf"][k]), 1e-6)
        for key in ["eval", "eval_pdf"]:
            for x, y in zip(a[key][k], b[key][k]):
                worst = max(worst, rel(x, y, floor))
        for key in ["pdf", "eval_pdf.pdf"]:
            worst = max(worst, rel(a[key][k], b[key][k], 1e-3 * max(b[key][k], 1e-6)))
        if worst > tol:
            raise AssertionError(f"{what}: wi, wo = {PAIRS[k]}: {a['eval_pdf'][k]}, {a['pdf'][k]} vs "
                                 f"{b['eval_pdf'][k]}, {b['pdf'][k]} (relative {worst:.2e} > {tol:.0e})")
    for k in range(len(SAMPLES)):
        failed_b = b["spdf"][k] == 0 or max(b["weight"][k]) == 0
        failed_a = a["spdf"][k] == 0 or max(a["weight"][k]) == 0
        if failed_b or failed_a:
            if failed_a != failed_b:
                raise AssertionError(f"{what}: sample {SAMPLES[k]}: one side failed ({a['spdf'][k]} vs {b['spdf'][k]})")
            continue
        d = math.sqrt(sum((x - y) ** 2 for x, y in zip(a["wo"][k], b["wo"][k])))
        delta = b["type"][k] & 0x1E1 != 0  # Null, Delta and Delta1D lobes: no density
        pdf_b = b["spdf"][k] if delta or not b_at else bp[k]
        weight_b = b["weight"][k] if delta or not b_at or pdf_b == 0 else [x / pdf_b for x in bv[k]]
        bad = d > tol or rel(a["spdf"][k], pdf_b, 1e-6) > tol \
            or any(rel(x, y, 1e-6) > tol for x, y in zip(a["weight"][k], weight_b)) \
            or (a["type"][k], a["comp"][k], a["eta"][k]) != (b["type"][k], b["comp"][k], b["eta"][k])
        if bad:
            raise AssertionError(f"{what}: sample {SAMPLES[k]}: type/comp/eta {(a['type'][k], a['comp'][k], a['eta'][k])} vs {(b['type'][k], b['comp'][k], b['eta'][k])}, wo {a['wo'][k]} pdf {a['spdf'][k]} weight "
                                 f"{a['weight'][k]} vs wo {b['wo'][k]} pdf {b['spdf'][k]} weight {b['weight'][k]}")
    return worst


def main():
    TWINS = [
        ('<bsdf type="lambert"><rgb name="reflectance" value="0.2, 0.6, 0.9"/></bsdf>',
         '<bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.9"/></bsdf>', 1e-6),
        ('<bsdf type="lambert"><texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.1, 0.2, 0.3"/>'
         '<rgb name="color1" value="0.8, 0.7, 0.6"/></texture></bsdf>',
         '<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.1, 0.2, 0.3"/>'
         '<rgb name="color1" value="0.8, 0.7, 0.6"/></texture></bsdf>', 1e-6),
    ]
    for dist, alpha in [("beckmann", 0.1), ("ggx", 0.3)]:
        extra = f'<string name="distribution" value="{dist}"/><float name="alpha" value="{alpha}"/><string name="material" value="Au"/>'
        TWINS.append((f'<bsdf type="torrancesparrow">{extra}</bsdf>', f'<bsdf type="roughconductor">{extra}</bsdf>', 1e-4))

    for variant in ["llvm_ad_rgb", "llvm_ad_spectral"]:
        for ours, theirs, tol in TWINS:
            b = load(variant, theirs)
            worst = compare(queries(variant, load(variant, ours)), queries(variant, b), tol, f"{variant} {ours}",
                            lambda wis, wos: at(variant, b, wis, wos))
            print(f"twin {variant} {ours}: worst {worst:.2e} (tolerance {tol:.0e})", flush=True)

    # Every plugin of the harness's table (plus textured parameters): llvm = scalar.
    # Bitmaps (4x4 texels, bilinear): a reflectance and a roughness.
    import os
    import tempfile

    TEX_DIR = tempfile.mkdtemp(prefix="lamina-llvm-tex-")
    mi.set_variant("scalar_rgb")
    COLOR_EXR = os.path.join(TEX_DIR, "color.exr")
    ALPHA_EXR = os.path.join(TEX_DIR, "alpha.exr")
    mi.Bitmap(mi.TensorXf([((i * 7) % 10) / 10 * 0.8 + 0.1 for i in range(48)], shape=(4, 4, 3))).write(COLOR_EXR)
    mi.Bitmap(mi.TensorXf([((i * 3) % 10) / 10 * 0.5 + 0.02 for i in range(16)], shape=(4, 4, 1))).write(ALPHA_EXR)
    EXTRA = [
        f'<bsdf type="roughcoating"><texture type="bitmap" name="alpha"><string name="filename" value="{ALPHA_EXR}"/>'
        f'<boolean name="raw" value="true"/></texture><bsdf type="torrancesparrow"><string name="material" value="Cu"/>'
        f'<texture type="bitmap" name="alpha"><string name="filename" value="{ALPHA_EXR}"/><boolean name="raw" value="true"/>'
        f'</texture></bsdf></bsdf>',
        f'<bsdf type="lambert"><texture type="bitmap" name="reflectance"><string name="filename" value="{COLOR_EXR}"/>'
        f'</texture></bsdf>',
        '<bsdf type="roughcoating"><string name="distribution" value="ggx"/><texture type="checkerboard" name="alpha">'
        '<float name="color0" value="0.05"/><float name="color1" value="0.4"/></texture>'
        '<bsdf type="lambert"><texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.1, 0.2, 0.3"/>'
        '<rgb name="color1" value="0.8, 0.7, 0.6"/></texture></bsdf></bsdf>',
    ]
    for xml in TABLE + EXTRA:
        for scalar, llvm in [("scalar_rgb", "llvm_ad_rgb"), ("scalar_spectral", "llvm_ad_spectral")]:
            b = load(scalar, xml)
            # The same code on both sides: the samples are compared as they are.
            worst = compare(queries(llvm, load(llvm, xml)), queries(scalar, b), 1e-5, f"{llvm} {xml}", None)
            print(f"same {llvm} {xml}: worst {worst:.2e} (tolerance 1e-05)", flush=True)
    TWIN_BITMAP = f'<texture type="bitmap" name="reflectance"><string name="filename" value="{COLOR_EXR}"/></texture>'
    for variant in ["llvm_ad_rgb", "llvm_ad_spectral"]:
        b = load(variant, f'<bsdf type="diffuse">{TWIN_BITMAP}</bsdf>')
        worst = compare(queries(variant, load(variant, f'<bsdf type="lambert">{TWIN_BITMAP}</bsdf>')), queries(variant, b),
                        1e-6, f"{variant} bitmap lambert", lambda wis, wos: at(variant, b, wis, wos))
        print(f"twin {variant} bitmap lambert vs diffuse: worst {worst:.2e} (tolerance 1e-06)", flush=True)
    # Any other variant: a clear error naming the supported ones.
    try:
        load("llvm_ad_mono", '<bsdf type="lambert"/>')
        raise AssertionError("lambert loaded in llvm_ad_mono")
    except RuntimeError as e:
        assert "llvm_ad_rgb" in str(e) and "scalar_spectral" in str(e), e
        print("unsupported:", str(e).splitlines()[-1], flush=True)
    import shutil
    shutil.rmtree(TEX_DIR, ignore_errors=True)
    print("ok")


if __name__ == "__main__":
    main()
