//! No panic crosses the bridge: a forced internal error (a panic inside
//! lamina_material_create, triggered by LAMINA_TEST_PANIC) arrives in Mitsuba
//! as an ordinary exception with a message, and the process stays alive.
//! (Its own test binary: the variable must not leak into other tests.)

use lamina_tools::host::MitsubaBsdf;

#[test]
fn forced_internal_error_is_a_mitsuba_exception() {
    // Load once before, so the plugin library is initialised normally.
    assert!(MitsubaBsdf::load("scalar_rgb", r#"<bsdf type="lambert"/>"#).is_ok());
    std::env::set_var("LAMINA_TEST_PANIC", "1");
    let e = MitsubaBsdf::load("scalar_rgb", r#"<bsdf type="torrancesparrow"/>"#).err().expect("must fail");
    std::env::remove_var("LAMINA_TEST_PANIC");
    assert!(e.contains("internal error in lamina") && e.contains("LAMINA_TEST_PANIC"), "{e}");
    // Alive, and lamina works again.
    assert!(MitsubaBsdf::load("scalar_rgb", r#"<bsdf type="torrancesparrow"/>"#).is_ok());
}
