//! The model table through the C ABI (`lamina_model_*`) is lamina's own
//! declaration (`lamina_core::material::MODELS`), name for name and field
//! for field, with the host kinds the Mitsuba plugin reads its properties
//! by; out-of-range indices give NULL, 0 or LAMINA_ERROR_ARGUMENT.

use lamina::*;
use lamina_core::material::{Host, MODELS};
use std::ffi::CStr;

fn text(p: *const std::ffi::c_char) -> String {
    assert!(!p.is_null());
    // SAFETY: the ABI returns static NUL-terminated strings.
    unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_string()
}

#[test]
fn table_is_the_core_declaration() {
    assert_eq!(lamina_model_count() as usize, MODELS.len());
    for (i, m) in MODELS.iter().enumerate() {
        let i = i as u32;
        assert_eq!(text(lamina_model_name(i)), m.name);
        assert_eq!(lamina_model_field_count(i) as usize, m.fields.len(), "{}", m.name);
        for (j, f) in m.fields.iter().enumerate() {
            let mut out = lamina_field_info {
                name: std::ptr::null(),
                kind: lamina_field_kind::LAMINA_FIELD_INDEX,
                default_value: std::ptr::null(),
            };
            // SAFETY: `out` is a valid pointer.
            assert_eq!(unsafe { lamina_model_field(i, j as u32, &mut out) }, lamina_status::LAMINA_OK);
            assert_eq!(text(out.name), f.name);
            assert_eq!(text(out.default_value), f.default);
            assert_eq!(out.kind, lamina_field_kind::from(f.host), "{}.{}", m.name, f.name);
        }
    }
    // Spot checks of the kinds the plugin depends on.
    let kind = |model: &str, field: &str| {
        let m = MODELS.iter().find(|m| m.name == model).unwrap();
        m.fields.iter().find(|f| f.name == field).unwrap().host
    };
    assert_eq!(kind("roughcoating", "base"), Host::Base);
    assert_eq!(kind("roughcoating", "int_ior"), Host::CoatIor);
    assert_eq!(kind("roughcoating", "sigma_a"), Host::UnboundedTexture);
    assert_eq!(kind("torrancesparrow", "material"), Host::Conductor);
    assert_eq!(kind("torrancesparrow", "int_ior"), Host::Ior);
    assert_eq!(kind("lambert", "reflectance"), Host::Texture);
    assert!(!MODELS.iter().find(|m| m.name == "external").unwrap().is_plugin());
}

#[test]
fn out_of_range_is_an_error_not_a_crash() {
    let n = lamina_model_count();
    assert!(lamina_model_name(n).is_null());
    assert_eq!(lamina_model_field_count(n), 0);
    let mut out = lamina_field_info {
        name: std::ptr::null(),
        kind: lamina_field_kind::LAMINA_FIELD_INDEX,
        default_value: std::ptr::null(),
    };
    // SAFETY: valid or null pointers, as the ABI allows.
    unsafe {
        assert_eq!(lamina_model_field(n, 0, &mut out), lamina_status::LAMINA_ERROR_ARGUMENT);
        assert_eq!(lamina_model_field(0, 1000, &mut out), lamina_status::LAMINA_ERROR_ARGUMENT);
        assert_eq!(lamina_model_field(0, 0, std::ptr::null_mut()), lamina_status::LAMINA_ERROR_NULL);
    }
}
