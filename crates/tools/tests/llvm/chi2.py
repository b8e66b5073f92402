"""Mitsuba's own chi-square test (mi.chi2.ChiSquareTest with
mi.chi2.BSDFAdapter: 1e6 samples, 101x202 bins, significance 0.01 with
Sidak correction) on BSDFs in llvm_ad_rgb.

argv[1]: the plugin folder; argv[2]: a JSON list of [xml, [angles...]].
A BSDF with a delta lobe is tested per smooth component (a delta lobe has
no density the test could integrate). Where the test rejects at its default
pdf quadrature (ires = 4: 4x4 midpoint points per 1.8-degree bin), it is run
again with ires = 16, then 64: a lobe too sharp or too close to the horizon
for 4x4 points per bin is then integrated correctly (Mitsuba's own
roughconductor needs it exactly where lamina's plugins do), while a wrong
sampler or pdf stays rejected (the "python:" cases: a pdf 3 % too high, a
pdf of roughness 0.22 for samples of roughness 0.2).
Prints one JSON line per (xml, angle, component):
{"xml", "angle", "component", "tiers": [[ires, passed, p], ...]}."""
import json
import math
import sys

import drjit as dr
import mitsuba as mi

mi.set_variant("llvm_ad_rgb")
mi.file_resolver().append(sys.argv[1])
cases = json.load(open(sys.argv[2]))
DELTA = mi.BSDFFlags.Delta | mi.BSDFFlags.Delta1D
TIERS = [4, 16, 64]


class Mismatched(mi.BSDF):
    """Samples one built-in and reports the pdf of another (negative controls)."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        kind = props.get("kind")
        if kind == "pdf_high":
            self.s = self.p = mi.load_dict({"type": "diffuse"})
            self.scale = 1.03
        else:
            self.s = mi.load_dict({"type": "roughconductor", "distribution": "ggx", "alpha": 0.2})
            self.p = mi.load_dict({"type": "roughconductor", "distribution": "ggx", "alpha": 0.22})
            self.scale = 1.0
        self.m_flags = self.s.flags()
        self.m_components = [self.s.flags()]

    def sample(self, ctx, si, sample1, sample2, active=True):
        return self.s.sample(ctx, si, sample1, sample2, active)

    def eval(self, ctx, si, wo, active=True):
        return self.s.eval(ctx, si, wo, active)

    def pdf(self, ctx, si, wo, active=True):
        return self.p.pdf(ctx, si, wo, active) * self.scale

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

    def to_string(self):
        return "Mismatched"


mi.register_bsdf("lamina_test_mismatched", lambda props: Mismatched(props))


def run(bsdf_type, inner, wi, ctx, ires):
    sample_func, pdf_func = mi.chi2.BSDFAdapter(bsdf_type, inner, wi=wi, ctx=ctx)
    test = mi.chi2.ChiSquareTest(domain=mi.chi2.SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func,
                                 sample_dim=3, ires=ires)
    return bool(test.run()), float(test.p_value)


for xml, angles in cases:
    head, _, rest = xml.partition(">")
    bsdf_type = head.split('type="')[1].split('"')[0]
    inner = "" if head.endswith("/") else rest[: rest.rfind("</bsdf>")]
    bsdf = mi.load_string(xml.replace("<bsdf ", '<bsdf version="3.0.0" ', 1))
    n = bsdf.component_count()
    if any(bsdf.flags(i) & DELTA for i in range(n)):
        contexts = [(i, mi.BSDFContext(mi.TransportMode.Radiance, mi.BSDFFlags.All, i))
                    for i in range(n) if not bsdf.flags(i) & DELTA]
    else:
        contexts = [(None, mi.BSDFContext())]
    if not contexts:
        # Only delta lobes (smoothconductor, smoothdielectric): no density.
        for angle in angles:
            print(json.dumps({"xml": xml, "angle": angle, "component": None, "tiers": [], "delta_only": True}),
                  flush=True)
        continue
    for angle in angles:
        t = math.radians(angle)
        wi = [math.sin(t), 0.0, math.cos(t)]
        for component, ctx in contexts:
            tiers = []
            for ires in TIERS:
                passed, p = run(bsdf_type, inner, wi, ctx, ires)
                tiers.append([ires, passed, p])
                if passed:
                    break
            print(json.dumps({"xml": xml, "angle": angle, "component": component, "tiers": tiers}), flush=True)
