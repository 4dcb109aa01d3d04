//! The OpenAPI 3 document of the API (`GET /api/openapi.json`). Its paths come from the
//! `#[utoipa::path]` attribute on each handler, collected by the same `routes!` calls that
//! register the handlers with axum (utoipa-axum), so a route cannot exist without its entry.
//! The types here describe bodies that the handlers parse by hand (to name every bad field)
//! and the one error shape.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi, ToSchema};

#[derive(OpenApi)]
#[openapi(
    info(
        title = "sealdem",
        description = "DEM simulation of lunar regolith leaking through the spiral seal of a \
planetary drill: submit seal designs, follow jobs live, read their series and recordings. \
Designs are JSON in engineering units with the unit in each field name; GET /api/presets \
gives complete examples.",
        license(name = "MIT OR Apache-2.0")
    ),
    modifiers(&BearerToken),
    tags(
        (name = "service", description = "health, metrics, this document"),
        (name = "designs", description = "presets and the analytic estimate (paper Eq. 1-4)"),
        (name = "jobs", description = "simulation jobs: submit, follow, read results, cancel"),
        (name = "sweeps", description = "one job per combination of varied design fields"),
        (name = "workers", description = "what `sealdem worker`s on other hosts send the server"),
    )
)]
pub struct ApiDoc;

/// Declares the bearer token (`--token-file`) that mutating endpoints and live streams take.
struct BearerToken;

impl Modify for BearerToken {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// The body of every error response.
#[derive(Serialize, ToSchema)]
pub struct ErrorBody {
    pub error: ErrorDetail,
}

#[derive(Serialize, ToSchema)]
pub struct ErrorDetail {
    /// Machine-readable: bad_request, invalid_design, payload_too_large, unauthorized,
    /// not_found, method_not_allowed, conflict, queue_full, internal.
    pub code: String,
    /// One line for people.
    pub message: String,
    /// For `invalid_design`: each bad field by its path (`design.gap.slot_mm`).
    pub fields: Vec<FieldMessage>,
}

#[derive(Serialize, ToSchema)]
pub struct FieldMessage {
    pub path: String,
    pub message: String,
}

/// A job submission: a full design, or a preset; either with dotted-path overrides.
#[derive(Serialize, ToSchema)]
#[allow(dead_code)]
pub struct JobSubmission {
    /// A seal design (every field optional; defaults are the paper's G7 group).
    pub design: Option<Value>,
    /// A preset name from GET /api/presets (instead of `design`).
    #[schema(example = "quick")]
    pub preset: Option<String>,
    /// Dotted design paths to values, e.g. {"run.duration_s": 0.002}.
    pub overrides: Option<BTreeMap<String, Value>>,
}

/// A sweep: a job submission plus `vary`, dotted design paths each with its values; one job
/// per combination (the first path varies slowest), at most 256.
#[derive(Serialize, ToSchema)]
#[allow(dead_code)]
pub struct SweepSubmission {
    pub design: Option<Value>,
    #[schema(example = "quick")]
    pub preset: Option<String>,
    pub overrides: Option<BTreeMap<String, Value>>,
    /// e.g. {"sheath.surface.helix_angle_deg": [7, 10, 14]}
    pub vary: BTreeMap<String, Vec<Value>>,
}

/// A job submission plus optional η and inflow (defaults: the shipped calibration).
#[derive(Serialize, ToSchema)]
#[allow(dead_code)]
pub struct AnalyticRequest {
    pub design: Option<Value>,
    #[schema(example = "paper-sim-spiral")]
    pub preset: Option<String>,
    pub overrides: Option<BTreeMap<String, Value>>,
    /// η of Eq. 4 (kg·s/m³).
    pub eta_kg_s_per_m3: Option<f64>,
    /// The inflow φ_a at the entrance (g/s).
    pub inflow_g_per_s: Option<f64>,
}

/// The live stream's messages (WebSocket text frames, JSON): `status`, `progress` and
/// `sample` (with the sample's `index`, `t_s`, `leakage_g`, `gap_mass_g`, `torque_Nm`,
/// `axial_force_N` and the rest of the sample's fields).
#[derive(Serialize, ToSchema)]
#[allow(dead_code)]
pub struct LiveMessage {
    #[schema(example = "sample")]
    pub r#type: String,
}

/// The document as JSON.
pub fn document(api: &utoipa::openapi::OpenApi) -> Value {
    serde_json::to_value(api).expect("the OpenAPI document serialises")
}
