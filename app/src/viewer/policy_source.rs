//! Where the Policy panel's checkpoint comes from: the bundled one (`assets/policy/`) or a
//! checkpoint folder the user picks (native). Natively the bundled checkpoint is compiled into
//! the binary; the browser fetches it from the site's `policy/` folder the first time the panel
//! is opened, so the page's first frame never waits for it.

use std::rc::Rc;

use umr_core::policy::checkpoint::{CONFIG_FILE, CheckpointMeta, WEIGHTS_FILE, load_bytes};
use umr_core::policy::model::Policy;

/// A checkpoint ready to predict with.
pub struct LoadedPolicy {
    /// The network (shared with a prediction in progress).
    pub policy: Rc<Policy>,
    /// Its configuration, statistics and training record.
    pub meta: CheckpointMeta,
    /// Its parameter count.
    pub parameters: usize,
    /// Where it came from, for the panel.
    pub name: String,
}

/// Load a checkpoint from its two files' bytes; `name` names it in errors.
///
/// # Errors
/// The checkpoint's error, as text naming the file.
pub fn from_bytes(name: &str, config: &[u8], weights: &[u8]) -> Result<LoadedPolicy, String> {
    let config_name = format!("{name}/{CONFIG_FILE}");
    let weights_name = format!("{name}/{WEIGHTS_FILE}");
    let (policy, params, meta) =
        load_bytes(config, weights, (&config_name, &weights_name)).map_err(|e| e.to_string())?;
    Ok(LoadedPolicy {
        policy: Rc::new(policy),
        meta,
        parameters: params.count(),
        name: name.to_string(),
    })
}

/// The bundled checkpoint's name in the panel.
pub const BUNDLED_NAME: &str = "bundled (assets/policy)";

/// Native: the bundled checkpoint, compiled in.
#[cfg(not(target_arch = "wasm32"))]
const BUNDLED_CONFIG: &[u8] = include_bytes!("../../../assets/policy/config.json");
#[cfg(not(target_arch = "wasm32"))]
const BUNDLED_WEIGHTS: &[u8] = include_bytes!("../../../assets/policy/model.safetensors");

/// Native: load a checkpoint folder.
///
/// # Errors
/// The checkpoint's error, as text naming the file.
#[cfg(not(target_arch = "wasm32"))]
pub fn from_dir(dir: &std::path::Path) -> Result<LoadedPolicy, String> {
    let (policy, params, meta) =
        umr_core::policy::checkpoint::load(dir).map_err(|e| e.to_string())?;
    Ok(LoadedPolicy {
        policy: Rc::new(policy),
        meta,
        parameters: params.count(),
        name: dir.display().to_string(),
    })
}

/// A load of the bundled checkpoint, started once and polled every frame.
#[derive(Default)]
pub struct BundledLoad {
    started: bool,
    #[cfg(target_arch = "wasm32")]
    result: Rc<std::cell::RefCell<Option<Result<LoadedPolicy, String>>>>,
    #[cfg(not(target_arch = "wasm32"))]
    result: Option<Result<LoadedPolicy, String>>,
}

impl BundledLoad {
    /// Whether [`Self::start`] was called.
    #[must_use]
    pub fn started(&self) -> bool {
        self.started
    }

    /// Start loading (natively: load now); later calls do nothing.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn start(&mut self, _ctx: &egui::Context) {
        if !self.started {
            self.started = true;
            self.result = Some(from_bytes(BUNDLED_NAME, BUNDLED_CONFIG, BUNDLED_WEIGHTS));
        }
    }

    /// Start fetching `policy/config.json` and `policy/model.safetensors` from the site; the
    /// context repaints when they are in.
    #[cfg(target_arch = "wasm32")]
    pub fn start(&mut self, ctx: &egui::Context) {
        if self.started {
            return;
        }
        self.started = true;
        let slot = Rc::clone(&self.result);
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let loaded = async {
                let config = fetch_bytes(&format!("policy/{CONFIG_FILE}")).await?;
                let weights = fetch_bytes(&format!("policy/{WEIGHTS_FILE}")).await?;
                from_bytes(BUNDLED_NAME, &config, &weights)
            }
            .await;
            *slot.borrow_mut() = Some(loaded);
            ctx.request_repaint();
        });
    }

    /// The result, once (then `None` again).
    pub fn take(&mut self) -> Option<Result<LoadedPolicy, String>> {
        #[cfg(target_arch = "wasm32")]
        {
            self.result.borrow_mut().take()
        }
        #[cfg(not(target_arch = "wasm32"))]
        {
            self.result.take()
        }
    }
}

#[cfg(target_arch = "wasm32")]
async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
    use wasm_bindgen::JsCast as _;
    use wasm_bindgen_futures::JsFuture;
    let describe = |e: wasm_bindgen::JsValue| format!("{url}: {e:?}");
    let window = web_sys::window().ok_or_else(|| format!("{url}: no window to fetch from"))?;
    let response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(describe)?;
    let response: web_sys::Response = response.dyn_into().map_err(describe)?;
    if !response.ok() {
        return Err(format!("{url}: HTTP {}", response.status()));
    }
    let buffer = JsFuture::from(response.array_buffer().map_err(describe)?)
        .await
        .map_err(describe)?;
    Ok(js_sys::Uint8Array::new(&buffer).to_vec())
}
