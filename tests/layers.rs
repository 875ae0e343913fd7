//! The library's layers, checked from its source: every file under `src/` is parsed whole
//! (syn), every path into the crate is resolved to the module it names, and no module may
//! use a later layer or sit on a cycle of modules. `.ci/run` runs this test first, on its own.
//!
//! The layers, first to last, each using only those before it: math, projection, world,
//! filter, scene, shading, pipeline, io, scheduler. `validation` stands beside them and uses
//! math to pipeline (never io nor scheduler), and names of shading only its types and
//! constants (`VALIDATION_FROM_SHADING`: its references share no shading code with what they
//! judge); none of the layers uses it. `error.rs` and
//! `named.rs` are shared leaves: any module uses them, and they use only each other (the
//! leaves' own tests, `#[cfg(test)]` code, may use any layer: `named`'s test checks every
//! layer's closed choices against serde). `lib.rs` may only declare modules; `main.rs` and
//! `src/cli/` are the top and are not checked.
//!
//! What counts as a use: every path that starts `crate::`, `super::` or `self::`, or names a
//! child module, wherever it stands: `use` trees (grouped ones, `self`, renames and globs
//! included), types, expressions, patterns, macro paths, the tokens inside macro calls and
//! macro definitions (`$crate::`), attributes' tokens and the strings in them that name a path
//! (`#[serde(with = "crate::io::x")]`). Test code is read like the rest. A path is charged to
//! the innermost module around it (an inline `mod` is a module of its own) and names the
//! deepest module it passes through; a module using its own children is not an edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use proc_macro2::{Delimiter, Spacing, Span, TokenStream, TokenTree};
use syn::visit::{self, Visit};

/// The layers, first to last.
const ORDER: [&str; 9] = [
    "math",
    "projection",
    "world",
    "filter",
    "scene",
    "shading",
    "pipeline",
    "io",
    "scheduler",
];
/// Beside the layers: may use the layers up to and including `VALIDATION_USES_UP_TO`.
const VALIDATION: &str = "validation";
const VALIDATION_USES_UP_TO: &str = "pipeline";
/// What validation may name of shading: its types and constants, never a function (the
/// references share no shading code with what they judge; `validation::materials` computes
/// the materials from their definitions).
const VALIDATION_FROM_SHADING: [&str; 7] = [
    "Environment",
    "Material",
    "GlassMode",
    "Light",
    "LightPaths",
    "ChromeTable",
    "HIGHLIGHT_WIDTH",
];
/// Used by all; use only each other.
const LEAVES: [&str; 2] = ["error", "named"];
/// The top: not checked (and used by nothing in the library, which the compiler sees to:
/// the library does not build them).
const TOP: [&str; 2] = ["cli", "main"];

/// One path into the crate: where it is written, the module it is charged to and the module
/// it names.
#[derive(Clone, Debug)]
struct Edge {
    file: PathBuf,
    line: usize,
    from: String,
    to: String,
    /// The path as written (`crate::scheduler::run`).
    written: String,
    /// Under a `#[cfg(test)]` (or `cfg(any(test, ...))`) item.
    test: bool,
}

/// What the check found under a `src` folder.
#[derive(Debug, Default)]
struct Report {
    modules: BTreeSet<String>,
    edges: Vec<Edge>,
    /// One line per fault, `file:line: what`, sorted.
    faults: Vec<String>,
}

/// A file's module path: `scene/bvh.rs` is `scene::bvh`, `scene/mod.rs` is `scene`, `lib.rs`
/// the root (empty). `None` for the top (main.rs, cli/).
fn file_module(rel: &Path) -> Option<Vec<String>> {
    let mut parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if TOP.contains(&parts[0].as_str()) {
        return None;
    }
    if parts == ["lib"] {
        return Some(vec![]);
    }
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    Some(parts)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Whether `attrs` make an item test code: `#[cfg(test)]`, or a `cfg` whose predicate names
/// `test` anywhere (`any(test, ...)`).
fn is_test(attrs: &[syn::Attribute]) -> bool {
    fn names_test(ts: TokenStream) -> bool {
        ts.into_iter().any(|t| match t {
            TokenTree::Ident(i) => i == "test",
            TokenTree::Group(g) => names_test(g.stream()),
            _ => false,
        })
    }
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && match &a.meta {
                syn::Meta::List(l) => names_test(l.tokens.clone()),
                _ => false,
            }
    })
}

fn item_attrs(item: &syn::Item) -> &[syn::Attribute] {
    use syn::Item::*;
    match item {
        Const(i) => &i.attrs,
        Enum(i) => &i.attrs,
        ExternCrate(i) => &i.attrs,
        Fn(i) => &i.attrs,
        ForeignMod(i) => &i.attrs,
        Impl(i) => &i.attrs,
        Macro(i) => &i.attrs,
        Mod(i) => &i.attrs,
        Static(i) => &i.attrs,
        Struct(i) => &i.attrs,
        Trait(i) => &i.attrs,
        TraitAlias(i) => &i.attrs,
        Type(i) => &i.attrs,
        Union(i) => &i.attrs,
        Use(i) => &i.attrs,
        _ => &[],
    }
}

fn impl_item_attrs(item: &syn::ImplItem) -> &[syn::Attribute] {
    match item {
        syn::ImplItem::Const(i) => &i.attrs,
        syn::ImplItem::Fn(i) => &i.attrs,
        syn::ImplItem::Type(i) => &i.attrs,
        syn::ImplItem::Macro(i) => &i.attrs,
        _ => &[],
    }
}

fn trait_item_attrs(item: &syn::TraitItem) -> &[syn::Attribute] {
    match item {
        syn::TraitItem::Const(i) => &i.attrs,
        syn::TraitItem::Fn(i) => &i.attrs,
        syn::TraitItem::Type(i) => &i.attrs,
        syn::TraitItem::Macro(i) => &i.attrs,
        _ => &[],
    }
}

/// A path as written, before it is resolved: its segments (`crate`, `super`, `self` kept) and
/// where it starts.
struct RawPath {
    segments: Vec<String>,
    line: usize,
    /// The module it is written in.
    module: Vec<String>,
    test: bool,
}

/// Finds the inline modules of a file (so that paths can name them).
struct InlineModules<'a> {
    stack: Vec<String>,
    found: &'a mut BTreeSet<String>,
}

impl<'ast> Visit<'ast> for InlineModules<'_> {
    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        if m.content.is_some() {
            self.stack.push(m.ident.to_string());
            self.found.insert(self.stack.join("::"));
            visit::visit_item_mod(self, m);
            self.stack.pop();
        }
    }
}

/// Collects every path of a file.
struct Paths {
    module: Vec<String>,
    test_depth: usize,
    out: Vec<RawPath>,
}

fn line_of(span: Span) -> usize {
    span.start().line
}

impl Paths {
    fn push(&mut self, segments: Vec<String>, span: Span) {
        self.out.push(RawPath {
            segments,
            line: line_of(span),
            module: self.module.clone(),
            test: self.test_depth > 0,
        });
    }

    fn with_test<F: FnOnce(&mut Self)>(&mut self, test: bool, f: F) {
        self.test_depth += test as usize;
        f(self);
        self.test_depth -= test as usize;
    }

    fn use_tree(&mut self, prefix: &mut Vec<String>, tree: &syn::UseTree) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.use_tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => self.use_leaf(prefix, &n.ident),
            syn::UseTree::Rename(r) => self.use_leaf(prefix, &r.ident),
            syn::UseTree::Glob(g) => {
                let mut s = prefix.clone();
                s.push("*".into());
                self.push(s, g.star_token.span);
            }
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.use_tree(prefix, t);
                }
            }
        }
    }

    fn use_leaf(&mut self, prefix: &[String], ident: &syn::Ident) {
        let mut s = prefix.to_vec();
        // `use crate::io::{self}` names `crate::io`.
        if ident != "self" || s.is_empty() {
            s.push(ident.to_string());
        }
        self.push(s, ident.span());
    }

    /// Paths in a token stream (a macro's body, an attribute's arguments): `crate`, `super`
    /// or `self` followed by `::` and idents, or a braced group of such tails; and string
    /// literals that spell such a path.
    fn tokens(&mut self, ts: TokenStream) {
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        let mut i = 0;
        while i < toks.len() {
            match &toks[i] {
                TokenTree::Ident(id) if id == "crate" || id == "super" || id == "self" => {
                    let span = id.span();
                    let mut heads = vec![vec![id.to_string()]];
                    i = token_path(&toks, i + 1, &mut heads);
                    for h in heads {
                        if h.len() > 1 {
                            self.push(h, span);
                        }
                    }
                    continue;
                }
                TokenTree::Group(g) => self.tokens(g.stream()),
                TokenTree::Literal(l) => {
                    if let Ok(syn::Lit::Str(s)) = syn::parse_str::<syn::Lit>(&l.to_string()) {
                        self.string_path(&s.value(), l.span());
                    }
                }
                _ => {}
            }
            i += 1;
        }
    }

    /// A string that spells a path into the crate (serde's `with = "crate::io::x"`).
    fn string_path(&mut self, s: &str, span: Span) {
        let s = s.trim();
        if ["crate::", "super::", "self::"]
            .iter()
            .any(|p| s.starts_with(p))
        {
            let segments: Vec<String> = s
                .split("::")
                .map(|p| {
                    p.chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect()
                })
                .take_while(|p: &String| !p.is_empty())
                .collect();
            self.push(segments, span);
        }
    }
}

/// Whether `toks[i..]` starts with `::` (two joint colons); the index after it.
fn colons(toks: &[TokenTree], i: usize) -> Option<usize> {
    match (toks.get(i), toks.get(i + 1)) {
        (Some(TokenTree::Punct(a)), Some(TokenTree::Punct(b)))
            if a.as_char() == ':' && a.spacing() == Spacing::Joint && b.as_char() == ':' =>
        {
            Some(i + 2)
        }
        _ => None,
    }
}

/// Extends each of `heads` by the path tail at `toks[i..]` (`::a::b`, `::{a, b::c}`); the
/// index after the tail.
fn token_path(toks: &[TokenTree], mut i: usize, heads: &mut Vec<Vec<String>>) -> usize {
    while let Some(j) = colons(toks, i) {
        match toks.get(j) {
            Some(TokenTree::Ident(id)) => {
                for h in heads.iter_mut() {
                    h.push(id.to_string());
                }
                i = j + 1;
            }
            Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Brace => {
                let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                let mut grown = Vec::new();
                for part in inner.split(|t| matches!(t, TokenTree::Punct(p) if p.as_char() == ','))
                {
                    let Some(TokenTree::Ident(first)) = part.first() else {
                        continue;
                    };
                    let mut tails = vec![vec![first.to_string()]];
                    token_path(part, 1, &mut tails);
                    for h in heads.iter() {
                        for t in &tails {
                            let mut p = h.clone();
                            if t != &["self"] {
                                p.extend(t.iter().cloned());
                            }
                            grown.push(p);
                        }
                    }
                }
                *heads = grown;
                return j + 1;
            }
            _ => return i,
        }
    }
    i
}

impl<'ast> Visit<'ast> for Paths {
    fn visit_item(&mut self, item: &'ast syn::Item) {
        self.with_test(is_test(item_attrs(item)), |s| visit::visit_item(s, item));
    }

    fn visit_impl_item(&mut self, item: &'ast syn::ImplItem) {
        self.with_test(is_test(impl_item_attrs(item)), |s| {
            visit::visit_impl_item(s, item)
        });
    }

    fn visit_trait_item(&mut self, item: &'ast syn::TraitItem) {
        self.with_test(is_test(trait_item_attrs(item)), |s| {
            visit::visit_trait_item(s, item)
        });
    }

    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        for a in &m.attrs {
            self.visit_attribute(a);
        }
        if let Some((_, items)) = &m.content {
            self.module.push(m.ident.to_string());
            for i in items {
                self.visit_item(i);
            }
            self.module.pop();
        }
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        for a in &u.attrs {
            self.visit_attribute(a);
        }
        if u.leading_colon.is_none() {
            self.use_tree(&mut Vec::new(), &u.tree);
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        if p.leading_colon.is_none() {
            let segments = p.segments.iter().map(|s| s.ident.to_string()).collect();
            let span = p
                .segments
                .first()
                .map_or(Span::call_site(), |s| s.ident.span());
            self.push(segments, span);
        }
        visit::visit_path(self, p);
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        visit::visit_macro(self, m);
        self.tokens(m.tokens.clone());
    }

    fn visit_attribute(&mut self, a: &'ast syn::Attribute) {
        // Doc comments are prose.
        if a.path().is_ident("doc") {
            return;
        }
        match &a.meta {
            syn::Meta::Path(p) => self.visit_path(p),
            syn::Meta::List(l) => {
                self.visit_path(&l.path);
                self.tokens(l.tokens.clone());
            }
            syn::Meta::NameValue(nv) => {
                self.visit_path(&nv.path);
                if let syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Str(s),
                    ..
                }) = &nv.value
                {
                    self.string_path(&s.value(), s.span());
                } else {
                    self.visit_expr(&nv.value);
                }
            }
        }
    }
}

/// The module a written path names, if it is one of `modules` (the deepest it passes
/// through): `crate::` from the root, `super::` from the enclosing module's parent, `self::`
/// from the module itself, and a first segment that is a child module of the one it is
/// written in. `None` for paths that leave the crate or name no module (locals, std, a
/// type's associated item). `Some("")` is the crate root.
fn resolve(p: &RawPath, modules: &BTreeSet<String>) -> Option<String> {
    let mut abs: Vec<String> = match p.segments.first().map(String::as_str) {
        Some("crate") => p.segments[1..].to_vec(),
        Some("self") => {
            let mut m = p.module.clone();
            m.extend(p.segments[1..].iter().cloned());
            m
        }
        Some("super") => {
            let mut m = p.module.clone();
            let mut rest = &p.segments[..];
            while rest.first().is_some_and(|s| s == "super") {
                m.pop()?;
                rest = &rest[1..];
            }
            m.extend(rest.iter().cloned());
            m
        }
        Some(first) => {
            let mut m = p.module.clone();
            m.push(first.to_string());
            if !modules.contains(&m.join("::")) {
                return None;
            }
            m.extend(p.segments[1..].iter().cloned());
            m
        }
        None => return None,
    };
    while !abs.is_empty() && !modules.contains(&abs.join("::")) {
        abs.pop();
    }
    Some(abs.join("::"))
}

fn layer(module: &str) -> &str {
    module.split("::").next().unwrap_or("")
}

/// Why `edge` breaks the layers, if it does.
fn breaks(edge: &Edge) -> Option<String> {
    let (from, to) = (layer(&edge.from), layer(&edge.to));
    if from == to || LEAVES.contains(&to) {
        return None;
    }
    let rank = |l: &str| ORDER.iter().position(|o| *o == l);
    let why = if LEAVES.contains(&from) {
        if edge.test {
            return None;
        }
        "a shared leaf uses only the other leaves".to_string()
    } else if from == VALIDATION {
        let name = edge.written.rsplit("::").next().unwrap_or("");
        match rank(to) {
            _ if to == "shading" && !VALIDATION_FROM_SHADING.contains(&name) => format!(
                "validation names only shading's types and constants ({})",
                VALIDATION_FROM_SHADING.join(", ")
            ),
            Some(r) if r <= rank(VALIDATION_USES_UP_TO).unwrap() => return None,
            _ => format!("validation uses only math to {VALIDATION_USES_UP_TO}"),
        }
    } else if to == VALIDATION {
        "no layer uses validation".to_string()
    } else {
        match (rank(from), rank(to)) {
            (Some(f), Some(t)) if t < f => return None,
            (Some(_), Some(_)) => format!("{to} is a later layer than {from}"),
            _ => format!("{from} may not use {to}"),
        }
    };
    Some(why)
}

/// The cycles of the module graph (each as the modules around it, the first repeated last),
/// found by depth-first search in name order.
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    fn dfs(
        u: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        found: &mut Vec<Vec<String>>,
    ) {
        state.insert(u.to_string(), 1);
        stack.push(u.to_string());
        for v in graph.get(u).into_iter().flatten() {
            match state.get(v.as_str()) {
                Some(1) => {
                    let at = stack.iter().position(|s| s == v).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(v.clone());
                    found.push(c);
                }
                Some(_) => {}
                None => dfs(v, graph, state, stack, found),
            }
        }
        stack.pop();
        state.insert(u.to_string(), 2);
    }
    let (mut state, mut stack, mut found) = (BTreeMap::new(), Vec::new(), Vec::new());
    for u in graph.keys() {
        if !state.contains_key(u) {
            dfs(u, graph, &mut state, &mut stack, &mut found);
        }
    }
    found
}

/// Checks the library under `src`; paths in the faults are relative to `src`'s parent.
fn check(src: &Path) -> Report {
    let base = src.parent().unwrap();
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut report = Report::default();
    let mut parsed = Vec::new();
    for path in files {
        let rel_src = path.strip_prefix(src).unwrap().to_path_buf();
        let shown = path.strip_prefix(base).unwrap().to_path_buf();
        let Some(module) = file_module(&rel_src) else {
            continue;
        };
        let text = std::fs::read_to_string(&path).unwrap();
        let ast = match syn::parse_file(&text) {
            Ok(a) => a,
            Err(e) => {
                let at = e.span().start();
                report.faults.push(format!(
                    "{}:{}: does not parse: {e}",
                    shown.display(),
                    at.line
                ));
                continue;
            }
        };
        let name = module.join("::");
        if module.is_empty() {
            // The root only declares the modules: a re-export there would hide what a path
            // `crate::Name` uses.
            for item in &ast.items {
                if !matches!(item, syn::Item::Mod(m) if m.content.is_none()) {
                    let line = line_of(syn::spanned::Spanned::span(item));
                    report.faults.push(format!(
                        "{}:{line}: lib.rs holds only `mod` declarations",
                        shown.display()
                    ));
                }
            }
            continue;
        }
        let top = module[0].as_str();
        if !(ORDER.contains(&top) || LEAVES.contains(&top) || top == VALIDATION) {
            report.faults.push(format!(
                "{}:1: module {name} is in no layer (tests/layers.rs lists them)",
                shown.display()
            ));
        }
        report.modules.insert(name.clone());
        let mut inline = BTreeSet::new();
        InlineModules {
            stack: module.clone(),
            found: &mut inline,
        }
        .visit_file(&ast);
        report.modules.extend(inline);
        parsed.push((shown, module, ast));
    }
    for (shown, module, ast) in &parsed {
        let mut v = Paths {
            module: module.clone(),
            test_depth: 0,
            out: Vec::new(),
        };
        v.visit_file(ast);
        for p in v.out {
            let Some(to) = resolve(&p, &report.modules) else {
                continue;
            };
            let from = p.module.join("::");
            let written = p.segments.join("::");
            if to.is_empty() {
                if p.segments.last().is_some_and(|s| s == "*") {
                    report.faults.push(format!(
                        "{}:{}: {from} globs the crate root ({written}): which layers it uses \
                         cannot be told",
                        shown.display(),
                        p.line
                    ));
                }
                continue;
            }
            if to == from || to.starts_with(&format!("{from}::")) {
                continue;
            }
            report.edges.push(Edge {
                file: shown.clone(),
                line: p.line,
                from,
                to,
                written,
                test: p.test,
            });
        }
    }
    for e in &report.edges {
        if let Some(why) = breaks(e) {
            report.faults.push(format!(
                "{}:{}: {} uses {} ({}{}): {why}",
                e.file.display(),
                e.line,
                e.from,
                e.to,
                e.written,
                if e.test { ", test code" } else { "" }
            ));
        }
    }
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for e in &report.edges {
        graph
            .entry(e.from.clone())
            .or_default()
            .insert(e.to.clone());
    }
    for c in cycles(&graph) {
        // Where the cycle's first edge is written.
        let e = report
            .edges
            .iter()
            .find(|e| e.from == c[0] && e.to == c[1])
            .unwrap();
        report.faults.push(format!(
            "{}:{}: a cycle of modules: {}",
            e.file.display(),
            e.line,
            c.join(" -> ")
        ));
    }
    report.faults.sort();
    report.faults.dedup();
    report
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_library_keeps_its_layers() {
    let r = check(&repo().join("src"));
    assert!(
        r.faults.is_empty(),
        "{} faults in the layers:\n{}",
        r.faults.len(),
        r.faults.join("\n")
    );
    // The check read the whole tree: every layer is there, and test code is among the edges
    // (scene/bvh.rs has a `#[cfg(test)]` on a method at line 112 and declares its tests,
    // `#[cfg(test)] mod tests;`, in scene/bvh/tests.rs, which use math's generator).
    for l in ORDER.iter().chain(LEAVES.iter()).chain([&VALIDATION]) {
        assert!(r.modules.contains(*l), "no module {l}");
    }
    assert!(r.edges.len() > 300, "{} edges", r.edges.len());
    assert!(
        r.edges
            .iter()
            .any(|e| e.file.ends_with("src/scene/bvh/tests.rs")
                && e.from == "scene::bvh::tests"
                && e.to == "math"),
        "scene/bvh/tests.rs (the tests scene/bvh.rs declares) was not read"
    );
}

/// The fixture under tests/fixtures/layers/src: a small tree with an upward import hidden
/// mid-file after a test module (in a grouped `use`, scene/bvh.rs line 23), one in a test
/// module, one in a macro's tokens, one through `super::super`, one in a serde attribute's
/// string, validation using io and scheduler and a shading function, a layer using
/// validation, a cycle within a
/// layer, and uses that are allowed (a leaf's tests, a module's own children, lower layers by
/// grouped imports). The check names each fault at its line, and only those.
#[test]
fn the_check_finds_the_hidden_upward_imports_of_the_fixture() {
    let r = check(&repo().join("tests/fixtures/layers/src"));
    let want = [
        "src/math/a.rs:3: a cycle of modules: math::a -> math::b -> math::a",
        "src/scene/bvh.rs:17: scene::bvh::tests uses io (crate::io::load, test code): io is a later layer than scene",
        "src/scene/bvh.rs:23: scene::bvh uses scheduler (crate::scheduler::run): scheduler is a later layer than scene",
        "src/scene/bvh.rs:23: scene::bvh uses scheduler::job (crate::scheduler::job::Job): scheduler is a later layer than scene",
        "src/scene/bvh.rs:26: scene::bvh uses io (super::super::io::save): io is a later layer than scene",
        "src/scene/bvh.rs:27: scene::bvh uses io (crate::io::load): io is a later layer than scene",
        "src/scene/mod.rs:5: scene uses validation (crate::validation::truth): no layer uses validation",
        "src/validation/mod.rs:3: validation uses io (crate::io::save): validation uses only math to pipeline",
        "src/validation/mod.rs:5: validation uses scheduler (crate::scheduler::run): validation uses only math to pipeline",
        "src/validation/mod.rs:7: validation uses shading::fresnel (crate::shading::fresnel::fresnel_dielectric): validation names only shading's types and constants (Environment, Material, GlassMode, Light, LightPaths, ChromeTable, HIGHLIGHT_WIDTH)",
    ];
    assert_eq!(
        r.faults,
        want,
        "got:\n{}\nwanted:\n{}",
        r.faults.join("\n"),
        want.join("\n")
    );
}
