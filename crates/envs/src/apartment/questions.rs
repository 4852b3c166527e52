//! Embodied QA's questions, written from the apartment's scene graph with templates.
//!
//! A template has a scope, a question and an answer, separated by `|`, one per line of a
//! templates file (`#` starts a comment):
//!
//! ```text
//! object | what color is the {object}? | {color}
//! ```
//!
//! - `object`: one question per product; names the product. Placeholders: `{object}`,
//!   `{color}`, `{material}`, `{kind}`, `{furniture}`, `{room}`.
//! - `pair`: one per product that shares its furniture with others; names them all. Adds
//!   `{neighbour}` (the others, "the A and the B").
//! - `count`: one per piece of furniture and kind of product on it; names those products.
//!   Placeholders: `{kinds}` (plural), `{furniture}`, `{room}`, `{count}`.
//! - `piece`: one per piece of furniture with products; names them all. Placeholders:
//!   `{furniture}`, `{room}`, `{objects}`.
//!
//! A question can be answered where every product it names is seen close by; questions with
//! the same text are asked once.

use std::collections::{BTreeSet, HashSet};

use super::layout::Layout;
use crate::error::ConfigError;

/// The built-in templates, in the file format.
pub const BUILT_IN_TEMPLATES: &str = "\
object | what color is the {object}? | {color}
object | what is the {object} made of? | {material}
object | which room is the {object} in? | the {room}
object | what is the {object} standing on? | the {furniture}
pair | what is next to the {object}? | {neighbour}
count | how many {kinds} are on the {furniture} in the {room}? | {count}
piece | what is on the {furniture} in the {room}? | {objects}
";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    Object,
    Pair,
    Count,
    Piece,
}

impl Scope {
    const NAMES: [&'static str; 4] = ["object", "pair", "count", "piece"];

    fn placeholders(self) -> &'static [&'static str] {
        match self {
            Scope::Object => &["object", "color", "material", "kind", "furniture", "room"],
            Scope::Pair => &["object", "color", "material", "kind", "furniture", "room", "neighbour"],
            Scope::Count => &["kinds", "furniture", "room", "count"],
            Scope::Piece => &["furniture", "room", "objects"],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Template {
    pub scope: Scope,
    pub question: String,
    pub answer: String,
}

/// A question with its answer and the products it names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Question {
    pub text: String,
    pub answer: String,
    pub named: Vec<u16>,
}

/// The templates of the file at `path`, or the built-in ones when `path` is empty.
pub fn templates(path: &str) -> Result<Vec<Template>, ConfigError> {
    if path.is_empty() {
        return parse(BUILT_IN_TEMPLATES, "the built-in templates");
    }
    let text =
        std::fs::read_to_string(path).map_err(|error| ConfigError::unreadable("goal_texts", path, error))?;
    parse(&text, path)
}

fn parse(text: &str, origin: &str) -> Result<Vec<Template>, ConfigError> {
    let bad =
        |line: usize, why: String| ConfigError::invalid("goal_texts", origin, format!("line {line}: {why}"));
    let mut templates = Vec::new();
    for (number, line) in text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())) {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split('|').map(str::trim).collect();
        let [scope, question, answer] = fields[..] else {
            return Err(bad(number, "expected SCOPE | QUESTION | ANSWER".into()));
        };
        let scope = match scope {
            "object" => Scope::Object,
            "pair" => Scope::Pair,
            "count" => Scope::Count,
            "piece" => Scope::Piece,
            other => {
                return Err(bad(
                    number,
                    format!("unknown scope '{other}' (accepted: {})", Scope::NAMES.join(", ")),
                ));
            }
        };
        for part in [question, answer] {
            for name in placeholders_in(part) {
                if !scope.placeholders().contains(&name) {
                    return Err(bad(
                        number,
                        format!(
                            "no {{{name}}} in scope {} (accepted: {})",
                            Scope::NAMES[scope as usize],
                            scope.placeholders().join(", ")
                        ),
                    ));
                }
            }
        }
        templates.push(Template { scope, question: question.into(), answer: answer.into() });
    }
    if templates.is_empty() {
        return Err(ConfigError::invalid("goal_texts", origin, "it holds no template"));
    }
    Ok(templates)
}

fn placeholders_in(text: &str) -> impl Iterator<Item = &str> {
    text.split('{').skip(1).filter_map(|rest| rest.split_once('}').map(|(name, _)| name))
}

fn fill(template: &str, values: &[(&str, String)]) -> String {
    values
        .iter()
        .fold(template.to_string(), |text, (name, value)| text.replace(&format!("{{{name}}}"), value))
}

/// Every question the templates ask of `layout`, in a fixed order, each text once.
pub fn generate(layout: &Layout, templates: &[Template]) -> Vec<Question> {
    let mut questions = Vec::new();
    let on_piece = |piece: u16| -> Vec<u16> {
        (0..layout.objects.len() as u16).filter(|&o| layout.objects[o as usize].piece == piece).collect()
    };
    let names = |objects: &[u16]| -> String {
        let names: Vec<String> =
            objects.iter().map(|&o| format!("the {}", layout.objects[o as usize].product.name)).collect();
        names.join(" and ")
    };
    for template in templates {
        let mut ask = |values: Vec<(&str, String)>, named: Vec<u16>| {
            questions.push(Question {
                text: fill(&template.question, &values),
                answer: fill(&template.answer, &values),
                named,
            });
        };
        match template.scope {
            Scope::Object | Scope::Pair => {
                for (index, object) in layout.objects.iter().enumerate() {
                    let index = index as u16;
                    let piece = &layout.pieces[object.piece as usize];
                    let mut values = vec![
                        ("object", object.product.name.to_string()),
                        ("color", object.product.color.to_string()),
                        ("material", object.product.material.to_string()),
                        ("kind", object.product.kind.to_string()),
                        ("furniture", piece.kind.name.to_string()),
                        ("room", layout.rooms[object.room as usize].kind.name.to_string()),
                    ];
                    if template.scope == Scope::Object {
                        ask(values, vec![index]);
                        continue;
                    }
                    let others: Vec<u16> =
                        on_piece(object.piece).into_iter().filter(|&o| o != index).collect();
                    if !others.is_empty() {
                        values.push(("neighbour", names(&others)));
                        ask(values, [vec![index], others].concat());
                    }
                }
            }
            Scope::Count | Scope::Piece => {
                for (piece_index, piece) in layout.pieces.iter().enumerate() {
                    let here = on_piece(piece_index as u16);
                    if here.is_empty() {
                        continue;
                    }
                    let place = vec![
                        ("furniture", piece.kind.name.to_string()),
                        ("room", layout.rooms[piece.room as usize].kind.name.to_string()),
                    ];
                    if template.scope == Scope::Piece {
                        ask([place, vec![("objects", names(&here))]].concat(), here);
                        continue;
                    }
                    let kinds: BTreeSet<&str> =
                        here.iter().map(|&o| layout.objects[o as usize].product.kind).collect();
                    for kind in kinds {
                        let of_kind: Vec<u16> = here
                            .iter()
                            .copied()
                            .filter(|&o| layout.objects[o as usize].product.kind == kind)
                            .collect();
                        let values = [
                            place.clone(),
                            vec![("kinds", plural(kind)), ("count", number_word(of_kind.len()))],
                        ]
                        .concat();
                        ask(values, of_kind);
                    }
                }
            }
        }
    }
    let mut seen = HashSet::new();
    questions.retain(|q| seen.insert(q.text.clone()));
    questions
}

fn plural(kind: &str) -> String {
    if kind.ends_with('x') { format!("{kind}es") } else { format!("{kind}s") }
}

fn number_word(n: usize) -> String {
    ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"]
        .get(n)
        .map_or(n.to_string(), |w| w.to_string())
}
