//! Fuzz the model-file loader: no input may panic, hang or allocate without
//! bound; valid models are also evaluated once at a point.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::FileModel;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = FileModel::from_str(text, "fuzz.toml") {
        let n = m.nx();
        let q = vec![0.3; n];
        let mut f = vec![0.0; n];
        let mut g = vec![0.0; n * m.nu()];
        m.fields(&q, &mut f, &mut g);
    }
});
