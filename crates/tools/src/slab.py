# The renders of `lamina slab` (src/slab.rs embeds this file and runs it with
# the Python of the pinned Mitsuba SDK, once per run).
#
# argv[1]: a JSON job written by slab.rs; the results go to job["out"].
# Every scene is one or more rectangles with normal +y (a rectangle's normal
# is +z in its own frame; rotate([1, 0, 0], -90) turns it to +y), scaled by
# job["extent"], and a batch of identical radiancemeters a little above the surface
# along wo, looking along -wo. Emitters: a constant environment of radiance 1
# (directional albedo) or a lat-long envmap black except a cap of radiance 1
# (lobe values). Progress lines go to stderr.

import json
import math
import os
import sys
import threading
import time

import mitsuba as mi

T = None  # mi.ScalarTransform4f, once the variant is set


def say(msg):
    print(msg, file=sys.stderr, flush=True)


EXTENT = 1e6  # set from the job


def rectangle(y, bsdf, **media):
    d = {
        "type": "rectangle",
        "to_world": T().translate([0.0, y, 0.0]) @ T().rotate([1, 0, 0], -90) @ T().scale(EXTENT),
        "bsdf": bsdf,
    }
    d.update(media)
    return d


def film(width):
    return {"type": "hdrfilm", "width": width, "height": 1, "rfilter": {"type": "box"}, "pixel_format": "rgb"}


def view_dir(theta_deg):
    t = math.radians(theta_deg)
    return [math.sin(t), math.cos(t), 0.0]


def sensor(theta_deg, pixels, lift):
    wo = view_dir(theta_deg)
    meter = {
        "type": "radiancemeter",
        "origin": [lift * c for c in wo],
        "direction": [-c for c in wo],
        "film": film(1),
    }
    if pixels == 1:
        return meter
    d = {"type": "batch", "film": film(pixels)}
    for i in range(pixels):
        d["meter%d" % i] = dict(meter)
    return d


def cap_centre(theta_deg, measure, offset_deg):
    """The mirror direction of the view (in the plane of incidence), or the
    direction `offset_deg` from it towards the normal (and beyond it)."""
    t = math.radians(theta_deg)
    if measure == "lobe-off":
        t = t - math.radians(offset_deg)
    return [-math.sin(t), math.cos(t), 0.0]


def cap_bitmap(centre, half_deg, width, sub=4):
    """A lat-long image (y up: pixel (u, v) looks along (sin t sin p, cos t,
    -sin t cos p), t = v pi, p = 2 pi u), 1 inside the cap, 0 outside, the
    cap's edge anti-aliased with sub x sub samples per pixel."""
    height = width // 2
    cos_half = math.cos(math.radians(half_deg))
    # Pixels whose centre is further than this from the edge are inside or
    # outside entirely (half a pixel diagonal at the equator, generous).
    margin = 1.5 * math.pi / height
    cx, cy, cz = centre
    data = [0.0] * (width * height * 3)
    for j in range(height):
        t0 = (j + 0.5) / height * math.pi
        for i in range(width):
            p0 = 2.0 * math.pi * (i + 0.5) / width
            st = math.sin(t0)
            d = st * math.sin(p0) * cx + math.cos(t0) * cy - st * math.cos(p0) * cz
            ang = math.acos(max(-1.0, min(1.0, d)))
            edge = ang - math.radians(half_deg)
            if edge > margin:
                continue
            if edge < -margin:
                v = 1.0
            else:
                n = 0
                for a in range(sub):
                    t = (j + (a + 0.5) / sub) / height * math.pi
                    st = math.sin(t)
                    ct = math.cos(t)
                    for b in range(sub):
                        p = 2.0 * math.pi * (i + (b + 0.5) / sub) / width
                        if st * math.sin(p) * cx + ct * cy - st * math.cos(p) * cz >= cos_half:
                            n += 1
                v = n / (sub * sub)
            k = 3 * (j * width + i)
            data[k] = data[k + 1] = data[k + 2] = v
    return mi.Bitmap(mi.TensorXf(data, shape=(height, width, 3)))


def slab_shapes(slab):
    """The stack as rectangles slab["gap"] apart, top interface at y = 0; an
    absorbing medium below interface k is its interior and the exterior of
    the next rectangle down."""
    shapes = []
    gap = slab["gap"]
    below = None
    y = 0.0
    for layer in slab["layers"]:
        media = {}
        if below is not None:
            media["exterior"] = below
        below = mi.load_dict(layer["medium"]) if layer.get("medium") else None
        if below is not None:
            media["interior"] = below
        shapes.append(rectangle(y, layer["bsdf"], **media))
        y -= gap
    media = {"exterior": below} if below is not None else {}
    shapes.append(rectangle(y, slab["base"], **media))
    return shapes


def scene(shapes, emitter, theta_deg, job, integrator):
    d = {
        "type": "scene",
        "integrator": {"type": integrator, "max_depth": job["max_depth"], "rr_depth": job["rr_depth"]},
        "emitter": emitter,
        "sensor": sensor(theta_deg, job["pixels"], job["lift"]),
    }
    for i, s in enumerate(shapes):
        d["shape%d" % i] = s
    return mi.load_dict(d)


def finite(x):
    """JSON has no NaN or Inf: those become null (NaN on the Rust side)."""
    return x if math.isfinite(x) else None


def render_values(sc, spp, seeds, pixels):
    """One RGB triple per (seed, pixel): independent replicates."""
    out = []
    for seed in seeds:
        v = [finite(float(x)) for x in mi.render(sc, spp=spp, seed=seed).array]
        for p in range(pixels):
            out.append([v[3 * p], v[3 * p + 1], v[3 * p + 2]])
    return out


def grey_channel(slab, c):
    """The slab with every medium's sigma_t reduced to its channel c (grey)."""
    layers = []
    for layer in slab["layers"]:
        layer = dict(layer)
        m = layer.get("medium")
        if m and isinstance(m["sigma_t"], dict):
            m = dict(m)
            m["sigma_t"] = float(m["sigma_t"]["value"][c])
            layer["medium"] = m
        layers.append(layer)
    out = dict(slab)
    out["layers"] = layers
    return out


def render_slab(slab, em, view, job, integ):
    """The slab's replicates. A chromatic medium is rendered once per
    channel with that channel's sigma_t as a grey medium: volpath's
    spectral MIS for a chromatic medium of albedo 0 weights a path whose
    distance was sampled in a dense channel by its transmittance in a thin
    one, and its outliers made the standard error ten times larger."""
    chromatic = any(l.get("medium") and isinstance(l["medium"]["sigma_t"], dict) for l in slab["layers"])
    if not chromatic:
        sc = scene(slab_shapes(slab), em, view, job, integ)
        return render_values(sc, slab["spp"], job["seeds"], job["pixels"])
    per = []
    for c in range(3):
        sc = scene(slab_shapes(grey_channel(slab, c)), em, view, job, integ)
        per.append(render_values(sc, slab["spp"], job["seeds"], job["pixels"]))
    return [[per[c][k][c] for c in range(3)] for k in range(len(per[0]))]


def main():
    global T, EXTENT
    with open(sys.argv[1]) as f:
        job = json.load(f)
    EXTENT = job["extent"]
    mi.set_variant("scalar_rgb")
    T = mi.ScalarTransform4f
    mi.file_resolver().append(job["plugins"])
    mi.set_log_level(mi.LogLevel.Error)

    t_start = time.time()
    bitmaps = {}

    def emitter(view, measure):
        if measure == "albedo":
            return {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}
        key = (view, measure)
        if key not in bitmaps:
            c = cap_centre(view, measure, job["offset_deg"])
            bitmaps[key] = cap_bitmap(c, job["cap_deg"], job["env_width"])
        return {"type": "envmap", "bitmap": bitmaps[key]}

    results = []
    n_stacks = len(job["stacks"])
    for si, st in enumerate(job["stacks"]):
        t0 = time.time()
        res = {"id": st["id"], "error": None, "cells": []}
        try:
            slab = st["slab"]
            integ = "volpath" if slab["volpath"] else "path"
            for view in st["views"]:
                for measure in job["measures"]:
                    em = emitter(view, measure)
                    t = time.time()
                    vals = render_slab(slab, em, view, job, integ)
                    res["cells"].append({"view": view, "measure": measure, "renderer": "slab", "values": vals,
                                         "seconds": time.time() - t})
                    for r in st["renderers"]:
                        t = time.time()
                        sc = scene([rectangle(0.0, r["bsdf"])], em, view, job, "path")
                        vals = render_values(sc, r["spp"], job["seeds"], job["pixels"])
                        res["cells"].append({"view": view, "measure": measure, "renderer": r["name"], "values": vals,
                                             "seconds": time.time() - t})
        except Exception as e:  # reported per stack, the run goes on
            res["error"] = "%s: %s" % (type(e).__name__, e)
        results.append(res)
        say("lamina slab: [%d/%d] %s %s (%.1f s, %.0f s in all)" % (
            si + 1, n_stacks, st["id"], "failed: " + res["error"] if res["error"] else "done",
            time.time() - t0, time.time() - t_start))

    with open(job["out"], "w") as f:
        json.dump({"stacks": results, "seconds": time.time() - t_start}, f)


def exit_with_parent():
    # A killed `lamina slab` cannot stop this process (it waits on it
    # without a signal handler); left alone it would render on for minutes.
    # When the parent is gone this process is re-parented: leave then.
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        say("lamina slab: the parent process is gone; stopping")
        os._exit(3)

    threading.Thread(target=watch, daemon=True).start()


if __name__ == "__main__":
    exit_with_parent()
    main()
