//! The API's one error type and its one JSON shape:
//! `{"error": {"code", "message", "fields": [{"path", "message"}]}}`. Internal errors are
//! logged with their cause and answered with a generic message; their details never reach
//! the client.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use sealdem_sim::scene::seal::design::FieldError;

use super::openapi::{ErrorBody, ErrorDetail, FieldMessage};

#[derive(Debug)]
pub enum ApiError {
    /// The body is not what the endpoint takes (not JSON, not an object).
    BadRequest(String),
    /// The design (or the request around it) is invalid; each error names its field.
    Invalid(Vec<FieldError>),
    PayloadTooLarge {
        limit: usize,
    },
    Unauthorized,
    NotFound(String),
    MethodNotAllowed,
    /// The request does not fit the job's state (cancelling a finished job).
    Conflict(String),
    QueueFull {
        limit: usize,
    },
    Internal(anyhow::Error),
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::Conflict(_) => StatusCode::CONFLICT,
            ApiError::QueueFull { .. } => StatusCode::TOO_MANY_REQUESTS,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    pub fn code(&self) -> &'static str {
        match self {
            ApiError::BadRequest(_) => "bad_request",
            ApiError::Invalid(_) => "invalid_design",
            ApiError::PayloadTooLarge { .. } => "payload_too_large",
            ApiError::Unauthorized => "unauthorized",
            ApiError::NotFound(_) => "not_found",
            ApiError::MethodNotAllowed => "method_not_allowed",
            ApiError::Conflict(_) => "conflict",
            ApiError::QueueFull { .. } => "queue_full",
            ApiError::Internal(_) => "internal",
        }
    }

    fn message(&self) -> String {
        match self {
            ApiError::BadRequest(m) | ApiError::NotFound(m) | ApiError::Conflict(m) => m.clone(),
            ApiError::Invalid(f) => match f.as_slice() {
                [] => "invalid request".into(),
                [one] => format!("{}: {}", one.path, one.message),
                [first, rest @ ..] => format!(
                    "{}: {} (and {} more)",
                    first.path,
                    first.message,
                    rest.len()
                ),
            },
            ApiError::PayloadTooLarge { limit } => {
                format!("the request body is larger than {limit} bytes")
            }
            ApiError::MethodNotAllowed => "this endpoint does not take that method".into(),
            ApiError::Unauthorized => {
                "this endpoint needs the header `Authorization: Bearer <token>` with the server's token".into()
            }
            ApiError::QueueFull { limit } => format!(
                "the queue is full ({limit} jobs waiting); try again when some have started"
            ),
            ApiError::Internal(_) => "internal error; the server log has the details".into(),
        }
    }

    /// A single invalid field.
    pub fn field(path: impl Into<String>, message: impl Into<String>) -> ApiError {
        ApiError::Invalid(vec![FieldError {
            path: path.into(),
            message: message.into(),
        }])
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(e) = &self {
            tracing::error!(error = format!("{e:#}"), "internal error");
        }
        let fields = match &self {
            ApiError::Invalid(f) => f
                .iter()
                .map(|e| FieldMessage {
                    path: e.path.clone(),
                    message: e.message.clone(),
                })
                .collect(),
            _ => Vec::new(),
        };
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code().into(),
                message: self.message(),
                fields,
            },
        };
        let mut r = (self.status(), Json(body)).into_response();
        if matches!(self, ApiError::Unauthorized) {
            r.headers_mut().insert(
                axum::http::header::WWW_AUTHENTICATE,
                axum::http::HeaderValue::from_static("Bearer"),
            );
        }
        r
    }
}

impl From<anyhow::Error> for ApiError {
    fn from(e: anyhow::Error) -> Self {
        ApiError::Internal(e)
    }
}

impl From<rusqlite::Error> for ApiError {
    fn from(e: rusqlite::Error) -> Self {
        ApiError::Internal(e.into())
    }
}

impl From<std::io::Error> for ApiError {
    fn from(e: std::io::Error) -> Self {
        ApiError::Internal(e.into())
    }
}
