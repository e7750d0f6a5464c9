//! Closed-form results the models are validated against.

pub mod closed_form;
