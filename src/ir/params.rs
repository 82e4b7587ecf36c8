//! [`ParamValues`]: values given to a scene's params, overriding their defaults.

/// Values for some of a scene's params, by index into [`super::Scene::params`]; the others
/// keep their defaults. Each value has four components (the unused ones are ignored).
/// Applied in order, so a later value for the same param wins.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParamValues(Vec<(usize, [f64; 4])>);

impl ParamValues {
    /// None: every param at its default.
    pub fn new() -> ParamValues {
        ParamValues(Vec::new())
    }

    /// Gives param `index` the value `value` (after any value given before).
    pub fn set(&mut self, index: usize, value: [f64; 4]) {
        self.0.push((index, value));
    }

    /// Whether every param keeps its default.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// The values in the order given: (param index, value).
    pub fn iter(&self) -> impl Iterator<Item = (usize, [f64; 4])> + '_ {
        self.0.iter().copied()
    }

    /// The values as (param index, value) pairs, in order.
    pub fn as_slice(&self) -> &[(usize, [f64; 4])] {
        &self.0
    }
}

impl From<Vec<(usize, [f64; 4])>> for ParamValues {
    fn from(v: Vec<(usize, [f64; 4])>) -> ParamValues {
        ParamValues(v)
    }
}

impl FromIterator<(usize, [f64; 4])> for ParamValues {
    fn from_iter<I: IntoIterator<Item = (usize, [f64; 4])>>(iter: I) -> ParamValues {
        ParamValues(iter.into_iter().collect())
    }
}

impl<'a> IntoIterator for &'a ParamValues {
    type Item = (usize, [f64; 4]);
    type IntoIter = std::iter::Copied<std::slice::Iter<'a, (usize, [f64; 4])>>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter().copied()
    }
}

impl IntoIterator for ParamValues {
    type Item = (usize, [f64; 4]);
    type IntoIter = std::vec::IntoIter<(usize, [f64; 4])>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}
