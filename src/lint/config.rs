//! Lint thresholds and levels, and the `[lint]` table of `sdfc.toml`.

use super::{code, Code, Level};

/// The largest `sdfc.toml` read (a reader stops one byte after it).
pub const MAX_CONFIG_BYTES: usize = 1 << 20;

/// What the linter checks against. Flags override the `sdfc.toml` table, which overrides
/// these defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// SDF004 fires below this precision (0 disables it).
    pub min_precision: f64,
    /// SDF001 fires above this Lipschitz bound.
    pub max_lipschitz: f64,
    /// SDF006 fires when the estimated σ(δ)/δ is below this.
    pub tangent_ratio: f64,
    /// SDF009 fires when a feature is smaller than this times the largest coordinate.
    pub f32_ratio: f64,
    /// Lints raised to errors.
    pub deny: Vec<Code>,
    /// Every warning becomes an error.
    pub deny_warnings: bool,
    /// Lints turned off.
    pub allow: Vec<Code>,
    /// Analyse the normalised field (`--normalize`).
    pub normalize: bool,
    /// Prove what the rules leave open over the scene's bounds (`--prove`, rules D0-D12).
    pub prove: bool,
    /// Theorem 1's δ: the tracer's tolerance ε (default `analysis::DEFAULT_DELTA`).
    pub delta: f64,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            min_precision: 0.0,
            max_lipschitz: 1.0,
            tangent_ratio: 0.2,
            f32_ratio: 1e-5,
            deny: Vec::new(),
            deny_warnings: false,
            allow: Vec::new(),
            normalize: false,
            prove: false,
            delta: crate::analysis::DEFAULT_DELTA,
        }
    }
}

/// Why an `sdfc.toml` could not be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("invalid TOML: {0}")]
    Syntax(String),
    #[error("`lint.{key}` must be {expected}")]
    Type { key: String, expected: &'static str },
    #[error("unknown lint `{0}` (see docs/lints.md)")]
    UnknownLint(String),
    #[error("unknown key `lint.{0}`")]
    UnknownKey(String),
    #[error("`{key}` must be {expected}, not {value}")]
    Value {
        key: &'static str,
        expected: &'static str,
        value: f64,
    },
}

impl Config {
    /// The level a finding of `c` is reported at.
    pub fn level(&self, c: Code) -> Level {
        if self.deny_warnings || self.deny.contains(&c) {
            Level::Error
        } else {
            c.level
        }
    }

    pub fn is_allowed(&self, c: Code) -> bool {
        self.allow.contains(&c)
    }

    /// Adds `--deny` values: a code, a name, or `warnings`.
    pub fn deny(&mut self, what: &str) -> Result<(), ConfigError> {
        if what.eq_ignore_ascii_case("warnings") {
            self.deny_warnings = true;
            return Ok(());
        }
        let c = code(what).ok_or_else(|| ConfigError::UnknownLint(what.to_string()))?;
        self.deny.push(c);
        Ok(())
    }

    /// Checks that every threshold is a number the lints can compare with: NaN or an
    /// infinity would turn a lint off (every comparison with NaN is false) or on for good.
    pub fn check(&self) -> Result<(), ConfigError> {
        // Each threshold must be finite; the Lipschitz limit positive, the others at least 0.
        let positive = |x: f64| x > 0.0;
        let at_least_0 = |x: f64| x >= 0.0;
        let checks = [
            (
                "max-lipschitz",
                self.max_lipschitz,
                "a positive finite number",
                positive(self.max_lipschitz),
            ),
            (
                "min-precision",
                self.min_precision,
                "a finite number at least 0",
                at_least_0(self.min_precision),
            ),
            (
                "tangent-ratio",
                self.tangent_ratio,
                "a finite number at least 0",
                at_least_0(self.tangent_ratio),
            ),
            (
                "f32-ratio",
                self.f32_ratio,
                "a finite number at least 0",
                at_least_0(self.f32_ratio),
            ),
            (
                "delta",
                self.delta,
                "a positive finite number",
                positive(self.delta),
            ),
        ];
        for (key, value, expected, ok) in checks {
            if !(value.is_finite() && ok) {
                return Err(ConfigError::Value {
                    key,
                    expected,
                    value,
                });
            }
        }
        Ok(())
    }

    /// Applies the `[lint]` table of an `sdfc.toml` text.
    pub fn apply_toml(&mut self, text: &str) -> Result<(), ConfigError> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Syntax(e.message().to_string()))?;
        let Some(lint) = doc.get("lint") else {
            return Ok(());
        };
        let Some(table) = lint.as_table() else {
            return Err(ConfigError::Type {
                key: String::new(),
                expected: "a table",
            });
        };
        for (key, value) in table {
            let num = || {
                value
                    .as_float()
                    .or_else(|| value.as_integer().map(|i| i as f64))
                    .ok_or_else(|| ConfigError::Type {
                        key: key.clone(),
                        expected: "a number",
                    })
            };
            let list = || -> Result<Vec<String>, ConfigError> {
                let err = || ConfigError::Type {
                    key: key.clone(),
                    expected: "a list of lint codes or names",
                };
                value
                    .as_array()
                    .ok_or_else(err)?
                    .iter()
                    .map(|v| v.as_str().map(str::to_string).ok_or_else(err))
                    .collect()
            };
            match key.as_str() {
                "min-precision" => self.min_precision = num()?,
                "max-lipschitz" => self.max_lipschitz = num()?,
                "tangent-ratio" => self.tangent_ratio = num()?,
                "f32-ratio" => self.f32_ratio = num()?,
                "delta" => self.delta = num()?,
                "normalize" => {
                    self.normalize = value.as_bool().ok_or_else(|| ConfigError::Type {
                        key: key.clone(),
                        expected: "true or false",
                    })?
                }
                "prove" => {
                    self.prove = value.as_bool().ok_or_else(|| ConfigError::Type {
                        key: key.clone(),
                        expected: "true or false",
                    })?
                }
                "deny" => {
                    for d in list()? {
                        self.deny(&d)?;
                    }
                }
                "allow" => {
                    for a in list()? {
                        let c = code(&a).ok_or(ConfigError::UnknownLint(a))?;
                        self.allow.push(c);
                    }
                }
                other => return Err(ConfigError::UnknownKey(other.to_string())),
            }
        }
        self.check()
    }
}
