//! Malformed scene input through Mitsuba itself: a table of bad parameters
//! for every lamina plugin — negative, NaN and out-of-range values, wrong
//! types, unknown names and choices, conflicting parameters, missing or
//! extra nested BSDFs, a bad nested BSDF, too deep a stack — each loaded
//! (a) through Python, the whole table in one interpreter (`mi.load_string`
//! in a try/except, then a good BSDF is loaded and evaluated: the process is
//! alive and usable), and (b) through the `mitsuba` command line, one
//! minimal scene per row (the renderer must exit with a non-zero status,
//! not a signal). Each error must name the parameter (or, for nested BSDFs,
//! say "nested BSDF"). The table is printed (plugin, input, error).

use std::path::{Path, PathBuf};
use std::process::Command;

/// (plugin, BSDF body XML, text the error must contain).
fn table() -> Vec<(&'static str, String, &'static str)> {
    let rows: &[(&str, &str, &str)] = &[
        ("lambert", r#"<float name="reflectance" value="-0.5"/>"#, "reflectance"),
        ("lambert", r#"<float name="reflectance" value="nan"/>"#, "reflectance"),
        ("lambert", r#"<string name="reflectance" value="red"/>"#, "reflectance"),
        ("lambert", r#"<float name="roughness" value="0.5"/>"#, "roughness"),
        ("lambert", r#"<bsdf type="diffuse"/>"#, "nested BSDF"),
        ("torrancesparrow", r#"<float name="alpha" value="-0.1"/>"#, "alpha"),
        ("torrancesparrow", r#"<float name="alpha" value="inf"/>"#, "alpha"),
        ("torrancesparrow", r#"<string name="distribution" value="phong"/>"#, "distribution"),
        ("torrancesparrow", r#"<string name="masking" value="ashikhmin"/>"#, "masking"),
        ("torrancesparrow", r#"<float name="eta" value="-1"/>"#, "eta"),
        ("torrancesparrow", r#"<float name="int_ior" value="-1.5"/>"#, "int_ior"),
        ("torrancesparrow", r#"<float name="alpha_u" value="0.1"/>"#, "alpha_v"),
        ("torrancesparrow", r#"<string name="material" value="Unobtainium"/>"#, "Unobtainium"),
        ("torrancesparrow", r#"<float name="int_ior" value="1.5"/><float name="k" value="2"/>"#, "int_ior"),
        ("torrancesparrow", r#"<string name="sample_visible" value="yes"/>"#, "sample_visible"),
        ("phong", r#"<float name="exponent" value="-1"/>"#, "exponent"),
        ("phong", r#"<float name="exponent" value="nan"/>"#, "exponent"),
        ("phong", r#"<float name="normalized" value="1"/>"#, "normalized"),
        ("blinnphong", r#"<float name="diffuse_reflectance" value="-1"/>"#, "diffuse_reflectance"),
        ("blinnphong", r#"<float name="shininess" value="10"/>"#, "shininess"),
        ("ward", r#"<string name="normalization" value="ashikhmin"/>"#, "normalization"),
        ("ward", r#"<float name="alpha" value="0.1"/><float name="alpha_u" value="0.2"/>"#, "alpha"),
        ("ward", r#"<float name="alpha_v" value="0.2"/>"#, "alpha_u"),
        ("lafortune", r#"<string name="lobes" value="1 2"/>"#, "lobes"),
        ("lafortune", "LOBES9", "lobes"),
        ("lafortune", r#"<float name="specular_reflectance" value="-1"/>"#, "specular_reflectance"),
        ("lafortune", r#"<float name="lobes" value="3"/>"#, "lobes"),
        ("strauss", r#"<float name="smoothness" value="1.5"/>"#, "smoothness"),
        ("strauss", r#"<float name="metalness" value="-0.1"/>"#, "metalness"),
        ("strauss", r#"<float name="transparency" value="nan"/>"#, "transparency"),
        ("orennayar", r#"<float name="sigma" value="-0.3"/>"#, "sigma"),
        ("orennayar", r#"<float name="sigma" value="0.3"/><float name="alpha" value="0.3"/>"#, "sigma"),
        ("orennayar", r#"<string name="form" value="fast"/>"#, "form"),
        ("smoothconductor", r#"<float name="k" value="-1"/>"#, "k"),
        ("smoothconductor", r#"<string name="material" value="Au"/><float name="eta" value="0.2"/>"#, "eta"),
        ("smoothconductor", r#"<float name="alpha" value="0.1"/>"#, "alpha"),
        ("smoothdielectric", r#"<float name="int_ior" value="0"/>"#, "int_ior"),
        ("smoothdielectric", r#"<string name="ext_ior" value="unobtainium"/>"#, "unobtainium"),
        ("smoothdielectric", r#"<float name="specular_transmittance" value="-1"/>"#, "specular_transmittance"),
        ("roughcoating", "", "nested BSDF"),
        ("roughcoating", r#"<bsdf type="lambert"/><bsdf type="diffuse"/>"#, "nested BSDF"),
        ("roughcoating", r#"<texture type="checkerboard" name="base"/>"#, "nested BSDF"),
        ("roughcoating", r#"<float name="alpha" value="-1"/><bsdf type="lambert"/>"#, "alpha"),
        ("roughcoating", r#"<float name="thickness" value="-1"/><bsdf type="lambert"/>"#, "thickness"),
        ("roughcoating", r#"<float name="sigma_a" value="-1"/><bsdf type="lambert"/>"#, "sigma_a"),
        ("roughcoating", r#"<string name="sampling" value="random"/><bsdf type="lambert"/>"#, "sampling"),
        (
            "roughcoating",
            r#"<string name="mode" value="reference"/><integer name="nsamples" value="0"/><bsdf type="lambert"/>"#,
            "nsamples",
        ),
        ("roughcoating", r#"<integer name="max_depth" value="8"/><bsdf type="lambert"/>"#, "max_depth"),
        ("roughcoating", r#"<float name="int_ior" value="nan"/><bsdf type="lambert"/>"#, "int_ior"),
        ("roughcoating", r#"<bsdf type="lambert"><float name="reflectance" value="-1"/></bsdf>"#, "reflectance"),
        ("coating", r#"<float name="alpha" value="0.1"/><bsdf type="lambert"/>"#, "alpha"),
        ("coating", "", "nested BSDF"),
        ("coating", r#"<string name="thickness" value="thin"/><bsdf type="lambert"/>"#, "thickness"),
        ("coating", r#"<string name="form" value="lecture"/><bsdf type="lambert"/>"#, "form"),
        ("coating", "DEEP17", "16 coatings"),
    ];
    rows.iter()
        .map(|&(plugin, body, needle)| {
            let body = match body {
                "LOBES9" => {
                    let lobes = ["-1 -1 1 20"; 9].join("; ");
                    format!(r#"<string name="lobes" value="{lobes}"/>"#)
                }
                // 17 coatings over Lambert: one more than a stack may have.
                "DEEP17" => {
                    let mut inner = r#"<bsdf type="lambert"/>"#.to_string();
                    for _ in 0..16 {
                        inner = format!(r#"<bsdf type="coating"><float name="int_ior" value="1.5"/>{inner}</bsdf>"#);
                    }
                    format!(r#"<float name="int_ior" value="1.5"/>{inner}"#)
                }
                b => b.to_string(),
            };
            (plugin, body, needle)
        })
        .collect()
}

fn bsdf_xml(plugin: &str, body: &str) -> String {
    format!(r#"<bsdf version="3.0.0" type="{plugin}">{body}</bsdf>"#)
}

/// The part of Mitsuba's message that matters, on one line: the plugin's
/// own error or the parser's, without the location prefix.
fn essence(e: &str) -> String {
    let one: String = e.split_whitespace().collect::<Vec<_>>().join(" ");
    let tail = match one.split_once("failed to instantiate ") {
        Some((_, r)) => r,
        None => one.split_once("): ").map_or(one.as_str(), |(_, r)| r),
    };
    let mut s: String = tail.chars().take(150).collect();
    if s.len() < tail.len() {
        s.push('…');
    }
    s
}

/// Every row through one Python interpreter: the error of each, then
/// "alive" and a value of a good BSDF.
fn python_errors(rows: &[(&str, String, &str)], plugins: &Path) -> Vec<Option<String>> {
    let xmls: Vec<String> = rows.iter().map(|(p, b, _)| bsdf_xml(p, b)).collect();
    let dir = scratch("py");
    let list = dir.join("rows.json");
    std::fs::write(&list, serde_json::to_string(&xmls).unwrap()).unwrap();
    let script = r#"
import json, sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
mi.file_resolver().append(sys.argv[1])
for i, xml in enumerate(json.load(open(sys.argv[2]))):
    try:
        mi.load_string(xml)
        print(json.dumps({"row": i, "error": None}), flush=True)
    except Exception as e:
        print(json.dumps({"row": i, "error": str(e)}), flush=True)
print("alive", flush=True)
b = mi.load_string('<bsdf version="3.0.0" type="lambert"><float name="reflectance" value="0.5"/></bsdf>')
si = mi.SurfaceInteraction3f()
si.wi = mi.Vector3f(0, 0, 1)
print("value", b.eval(mi.BSDFContext(), si, mi.Vector3f(0, 0, 1))[0], flush=True)
"#;
    let out = Command::new(lamina_tools::host::mitsuba_python())
        .arg("-c")
        .arg(script)
        .arg(plugins)
        .arg(&list)
        .output()
        .expect("run the Mitsuba Python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("\nalive\n"),
        "the Python process did not survive the table ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let value: f64 = stdout.lines().find_map(|l| l.strip_prefix("value ")).unwrap().trim().parse().unwrap();
    assert!((value - 0.5 / std::f64::consts::PI).abs() < 1e-6, "good BSDF after the table: {value}");
    let mut errors = vec![None; rows.len()];
    for line in stdout.lines().filter(|l| l.starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        errors[v["row"].as_u64().unwrap() as usize] = v["error"].as_str().map(str::to_string);
    }
    errors
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-bad-input-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One row through the command-line renderer: Err(message) when it failed
/// as it should (non-zero exit, no signal), Ok(output) when it did not.
fn cli_error(plugins: &Path, dir: &Path, i: usize, plugin: &str, body: &str) -> Result<String, String> {
    use std::os::unix::process::ExitStatusExt;
    let scene = dir.join(format!("row{i}.xml"));
    std::fs::write(
        &scene,
        format!(
            r#"<scene version="3.0.0">
    <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
    <shape type="sphere"><bsdf type="{plugin}">{body}</bsdf></shape>
</scene>
"#
        ),
    )
    .unwrap();
    let out = Command::new(lamina_tools::render::mitsuba_command())
        .args(["-m", "scalar_rgb", "-a"])
        .arg(plugins)
        .arg("-o")
        .arg(dir.join(format!("row{i}.exr")))
        .arg(&scene)
        .output()
        .expect("run mitsuba");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    if let Some(sig) = out.status.signal() {
        panic!("row {i} ({plugin} {body}): mitsuba died of signal {sig}:\n{text}");
    }
    if out.status.success() {
        Ok(text)
    } else {
        Err(text)
    }
}

#[test]
fn malformed_parameters_are_clear_errors_in_python_and_on_the_command_line() {
    let rows = table();
    assert!(rows.len() >= 30);
    let plugins = lamina_tools::host::plugin_dir().expect("lamina plugin folder (build first)");
    let py = python_errors(&rows, &plugins);
    let dir = scratch("cli");
    // The command line, two rows at a time (one renderer per core).
    let cli: Vec<Result<String, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|k| {
                let (rows, plugins, dir) = (&rows, &plugins, &dir);
                s.spawn(move || {
                    (k..rows.len())
                        .step_by(2)
                        .map(|i| (i, cli_error(plugins, dir, i, rows[i].0, &rows[i].1)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let mut all: Vec<_> = handles.into_iter().flat_map(|h| h.join().unwrap()).collect();
        all.sort_by_key(|(i, _)| *i);
        all.into_iter().map(|(_, r)| r).collect()
    });
    let mut failures = Vec::new();
    println!("| plugin | input | error (Python) |\n|---|---|---|");
    for (i, ((plugin, body, needle), (p, c))) in rows.iter().zip(py.iter().zip(&cli)).enumerate() {
        let shown = if body.len() > 90 { format!("{}…", &body[..90]) } else { body.clone() };
        let p_msg = p.as_deref().map(essence).unwrap_or_else(|| "LOADED".into());
        println!("| {plugin} | `{}` | {} |", shown, p_msg.replace('|', "\\|"));
        match p {
            None => failures.push(format!("row {i} {plugin} {body}: Python loaded it")),
            Some(e) if !e.contains(needle) => {
                failures.push(format!("row {i} {plugin} {body}: Python error does not name '{needle}': {e}"))
            }
            _ => {}
        }
        match c {
            Ok(out) => failures.push(format!("row {i} {plugin} {body}: the command line succeeded:\n{out}")),
            Err(e) if !e.contains(needle) => {
                failures.push(format!("row {i} {plugin} {body}: command-line error does not name '{needle}': {e}"))
            }
            _ => {}
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{} of {} checks failed:\n{}", failures.len(), 2 * rows.len(), failures.join("\n"));
}
