//! The standard library, parsed once per process.

use super::*;

pub(super) struct Prelude {
    /// One declaration per library entry, in `stdlib::entries` order.
    pub(super) decls: Vec<ast::FnDecl>,
    pub(super) by_name: HashMap<&'static str, Vec<EntryId>>,
}

impl Prelude {
    /// The declaration of a library entry (every id names one: the table is checked
    /// against `stdlib::entries` when it is built).
    pub(super) fn decl(&self, id: EntryId) -> &ast::FnDecl {
        &self.decls[id.index()]
    }
}

pub(super) fn prelude() -> Result<&'static Prelude, &'static Vec<Diagnostic>> {
    static PRELUDE: OnceLock<Result<Prelude, Vec<Diagnostic>>> = OnceLock::new();
    PRELUDE
        .get_or_init(|| {
            let (tree, diags) = crate::syntax::parse(FileId::STDLIB, stdlib::prelude_source());
            if !diags.is_empty() {
                return Err(diags
                    .into_iter()
                    .map(|d| Diagnostic {
                        severity: crate::diagnostic::Severity::Bug,
                        ..d
                    })
                    .collect());
            }
            let entries: Vec<&stdlib::Entry> = stdlib::entries().collect();
            let mut decls = Vec::new();
            for item in tree.items {
                match item {
                    Item::Fn(f) => decls.push(f),
                    _ => {
                        return Err(vec![Diagnostic::bug(
                            "the standard library holds an item that is not a `fn`",
                        )])
                    }
                }
            }
            if decls.len() != entries.len()
                || decls
                    .iter()
                    .zip(&entries)
                    .any(|(d, e)| d.name.name != e.name)
            {
                return Err(vec![Diagnostic::bug(
                    "standard library entries and their sources do not match",
                )]);
            }
            let mut by_name: HashMap<&'static str, Vec<EntryId>> = HashMap::new();
            for (id, e) in stdlib::entry_ids() {
                by_name.entry(e.name).or_default().push(id);
            }
            Ok(Prelude { decls, by_name })
        })
        .as_ref()
}

/// Checks the whole standard library (every entry lowers without a diagnostic).
pub fn check_stdlib() -> Vec<Diagnostic> {
    let prelude = match prelude() {
        Ok(p) => p,
        Err(d) => return d.clone(),
    };
    let mut cx = Lower::new(FileId::STDLIB, prelude);
    for i in 0..prelude.decls.len() {
        cx.library_function(EntryId(i as u32), Span::new(FileId::STDLIB, 0, 0));
    }
    cx.diags
}
