"""Mitsuba's own chi-square test (mi.chi2.ChiSquareTest with
mi.chi2.BSDFAdapter, its defaults: 1e6 samples, 101x202 bins, significance
0.01 with Sidak correction) on lamina plugins and built-ins in llvm_ad_rgb.
argv[1]: the plugin folder; argv[2]: a JSON list of [xml, [angles...]].
Prints one JSON line per (xml, angle): {"xml", "angle", "passed", "p"}."""
import json
import math
import sys

import drjit as dr
import mitsuba as mi

mi.set_variant("llvm_ad_rgb")
mi.file_resolver().append(sys.argv[1])
cases = json.load(open(sys.argv[2]))
for xml, angles in cases:
    head, _, rest = xml.partition(">")
    bsdf_type = head.split('type="')[1].split('"')[0]
    if head.endswith("/"):
        inner = ""
    else:
        inner = rest[: rest.rfind("</bsdf>")]
    for angle in angles:
        t = math.radians(angle)
        wi = [math.sin(t), 0.0, math.cos(t)]
        sample_func, pdf_func = mi.chi2.BSDFAdapter(bsdf_type, inner, wi=wi)
        test = mi.chi2.ChiSquareTest(domain=mi.chi2.SphericalDomain(), sample_func=sample_func,
                                     pdf_func=pdf_func, sample_dim=3)
        passed = bool(test.run())
        print(json.dumps({"xml": xml, "angle": angle, "passed": passed, "p": float(test.p_value)}), flush=True)
