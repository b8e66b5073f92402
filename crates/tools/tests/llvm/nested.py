"""A lamina coat over a nested Mitsuba BSDF in the LLVM variants
(crates/tools/tests/llvm.rs runs this with the plugin folder as argv[1] and
a JSON list of nested BSDFs' XML as argv[2]).

Each nested BSDF under a roughcoating and a coating (and a stack of two
coats over the first and the fourth: the list's roughconductor and
roughplastic) gives in llvm_ad_rgb and llvm_ad_spectral what it gives in
scalar_rgb and scalar_spectral, to 1e-5 relative (queries.py's comparison: eval, pdf,
eval_pdf over 37 x 37 direction pairs; of the 592 samples, the direction
within 1e-5 and the pdf and weight against the scalar variant's eval_pdf at
the LLVM one's direction: the nested BSDF samples with Dr.Jit's sin, cos and
sqrt on one side and the C library's on the other, whose last bits differ,
and two coats' refractions amplify that in wo to ~5e-6, where a glossy
lobe's value is ill-conditioned: 3e-5 relative in pdf, measured).
In the scalar variants lamina calls the nested BSDF per query; in the LLVM
ones the shim replays each query over rounds whose external calls Dr.Jit
answers (plugins.cpp, docs/llvm.md): the same Rust code on the same
answers, so only Mitsuba's float paths between the variants differ (the
residual queries.py allows). The same for two coats over a plastic with
each component and two lobe types selected, and in importance mode
(llvm_ad_rgb). Then: the random
walk over a nested BSDF is a clear error in the LLVM variants.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import queries as q  # noqa: E402  (the helpers; its main() is not run)

# A 4 x 4 bitmap for the entries that name {BITMAP} (a texture Dr.Jit looks
# up inside the kernel, between the rounds).
import tempfile  # noqa: E402

import mitsuba as mi  # noqa: E402

TEX_DIR = tempfile.mkdtemp(prefix="lamina-llvm-nested-")
BITMAP = os.path.join(TEX_DIR, "color.exr")
mi.set_variant("scalar_rgb")
mi.Bitmap(mi.TensorXf([((i * 7) % 10) / 10 * 0.8 + 0.1 for i in range(48)], shape=(4, 4, 3))).write(BITMAP)
NESTED = [x.replace("{BITMAP}", BITMAP) for x in json.load(open(sys.argv[2]))]

COATS = [
    '<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.15"/>{}</bsdf>',
    '<bsdf type="coating"><rgb name="sigma_a" value="0.3, 0.1, 0.05"/>{}</bsdf>',
    # Two coats, the outer one's roughness textured (slots before the answers).
    '<bsdf type="roughcoating"><texture type="checkerboard" name="alpha"><float name="color0" value="0.05"/>'
    '<float name="color1" value="0.25"/></texture><float name="int_ior" value="1.6"/>'
    '<bsdf type="roughcoating"><float name="alpha" value="0.3"/><float name="ext_ior" value="1.6"/>'
    '<float name="int_ior" value="1.4"/>{}</bsdf></bsdf>',
]

for i, nested in enumerate(NESTED):
    # Two coats over the glossy conductor and the plastic only (time).
    for coat in COATS if i in (0, 3) else COATS[:2]:
        xml = coat.format(nested)
        for scalar, llvm in [("scalar_rgb", "llvm_ad_rgb"), ("scalar_spectral", "llvm_ad_spectral")]:
            b = q.load(scalar, xml)
            worst = q.compare(q.queries(llvm, q.load(llvm, xml)), q.queries(scalar, b), 1e-5, f"{llvm} {xml}",
                              lambda wis, wos: q.at(scalar, b, wis, wos))
            print(f"same {llvm} {xml}: worst {worst:.2e} (tolerance 1e-05)", flush=True)

# Lobe selection: the shim evaluates the nested BSDF with the query's
# context, its component index shifted by one per layer (the rule
# crates/core/tests/external_calls.rs checks lamina keeps). Two coats over a
# plastic: components 2, 3 (the plastic's) and 4 (none), a diffuse-only and
# a glossy-only mask, and importance transport (the mode passed through).
# (The plastic's diffuse lobe comes out bit-equal.)
STACK = COATS[2].format(NESTED[3])
SELECTIONS = [(0x1FF, c) for c in (2, 3, 4)] + [(0x2, 0xFFFFFFFF), (0x8, 0xFFFFFFFF), (0x1FF, 0xFFFFFFFF, True)]
# An index-matched coat without absorption vanishes from lamina's stack: one
# layer over the plastic, not two (components 1 and 2 are the plastic's).
VANISHING = ('<bsdf type="coating"><float name="int_ior" value="1"/><float name="ext_ior" value="1"/>'
             + COATS[0].format(NESTED[3]) + '</bsdf>')
CASES = [(STACK, sel) for sel in SELECTIONS] + [(VANISHING, (0x1FF, 1)), (VANISHING, (0x1FF, 2))]
for xml, sel in CASES:
    for scalar, llvm in [("scalar_rgb", "llvm_ad_rgb")]:
        b = q.load(scalar, xml)
        worst = q.compare(q.queries(llvm, q.load(llvm, xml), sel), q.queries(scalar, b, sel), 1e-5,
                          f"{llvm} {sel} {xml}", lambda wis, wos: q.at(scalar, b, wis, wos, sel))
        print(f"selected {llvm} {sel}: worst {worst:.2e} (tolerance 1e-05)", flush=True)

for variant in ["llvm_ad_rgb", "llvm_ad_spectral"]:
    try:
        q.load(variant, '<bsdf type="roughcoating"><string name="mode" value="reference"/>'
               '<bsdf type="roughconductor"/></bsdf>')
        raise AssertionError(f"the walk over a nested Mitsuba BSDF loaded in {variant}")
    except RuntimeError as e:
        assert "reference" in str(e) and "scalar variants only" in str(e), e
        print("walk:", str(e).splitlines()[-1], flush=True)
import shutil  # noqa: E402

shutil.rmtree(TEX_DIR, ignore_errors=True)
print("ok")
