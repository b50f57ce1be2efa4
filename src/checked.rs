//! Checked configurations: one pattern for every set of settings a user can give (after
//! linfa's `ParamGuard`).
//!
//! A configuration is a plain struct with public fields, `XConfig`, that anyone can build
//! and change. [`Validate::validate`] checks it once and returns `ValidXConfig` (or, where
//! the checked form is the working object itself, that object: [`ActionSelector`]), whose
//! fields are private, so holding one proves the check passed; read it through `Deref`. The
//! error names the offending setting. Constructors that run a model, a navigator or a
//! driver take the checked form, so nothing downstream re-checks or panics on user input.
//!
//! | settings | checked form | error |
//! |---|---|---|
//! | [`LearnerConfig`] | [`ValidLearnerConfig`] | [`crate::learn::config::LearnerConfigError`] |
//! | [`ControllerConfig`] | [`ValidControllerConfig`] | [`crate::learn::controller::ControllerConfigError`] |
//! | [`SelectionConfig`] | [`ActionSelector`] | [`crate::nav::select::SelectionConfigError`] |
//! | [`NavConfig`] | [`ValidNavConfig`] | [`crate::nav::NavConfigError`] |
//! | [`CameraConfig`] | [`ValidCameraConfig`] | [`crate::camera::config::CameraConfigError`] |
//! | [`DriverConfig`] | [`ValidDriverConfig`] | [`crate::scip::driver::DriverConfigError`] |
//! | [`SafetyConfig`] | [`ValidSafetyConfig`] | [`crate::safety::SafetyConfigError`] |
//! | [`ExperimentConfig`] | itself | [`crate::experiment::config::ExperimentConfigError`] |
//! | [`GpConfig`] | itself | [`crate::learn::controller::ControllerConfigError`] |
//! | [`SimConfig`] | itself | [`crate::sim::SimConfigError`] |
//! | each node's parameters ([`crate::ros::nodes`]) | the node's checked settings | [`crate::ros::params::SettingsError`] |
//!
//! [`LearnerConfig`]: crate::learn::config::LearnerConfig
//! [`ValidLearnerConfig`]: crate::learn::config::ValidLearnerConfig
//! [`ControllerConfig`]: crate::learn::controller::ControllerConfig
//! [`ValidControllerConfig`]: crate::learn::controller::ValidControllerConfig
//! [`SelectionConfig`]: crate::nav::select::SelectionConfig
//! [`ActionSelector`]: crate::nav::select::ActionSelector
//! [`NavConfig`]: crate::nav::NavConfig
//! [`ValidNavConfig`]: crate::nav::navigator::ValidNavConfig
//! [`CameraConfig`]: crate::camera::config::CameraConfig
//! [`ValidCameraConfig`]: crate::camera::config::ValidCameraConfig
//! [`DriverConfig`]: crate::scip::driver::DriverConfig
//! [`ValidDriverConfig`]: crate::scip::driver::ValidDriverConfig
//! [`SafetyConfig`]: crate::safety::SafetyConfig
//! [`ValidSafetyConfig`]: crate::safety::ValidSafetyConfig
//! [`ExperimentConfig`]: crate::experiment::config::ExperimentConfig
//! [`GpConfig`]: crate::learn::controller::GpConfig
//! [`SimConfig`]: crate::sim::SimConfig

/// A configuration that is checked once into its valid form.
///
/// ```
/// use radae_nav::checked::Validate;
/// use radae_nav::nav::NavConfig;
/// let bad = NavConfig { batch_size: 0, ..NavConfig::default() };
/// assert!(bad.validate().unwrap_err().to_string().contains("batch_size"));
/// ```
pub trait Validate {
    /// The checked form.
    type Valid;
    /// Why a configuration was refused; it names the setting.
    type Error: std::error::Error;

    /// Checks every setting; the checked form, or the first setting found wrong.
    fn validate(self) -> Result<Self::Valid, Self::Error>;
}
