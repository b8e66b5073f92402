//! `lamina report`: placeholder replaced below.
pub fn run(_out: &std::path::Path) -> Result<(), String> {
    Err("not built yet".into())
}
