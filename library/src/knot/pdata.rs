//! The P-data matrix of §II-A/§II-B: a knot diagram around a bar as a 3 × M integer matrix.
//!
//! Each column is one passage of the rope through a crossing of the projected diagram, in order
//! from the start terminal (`docs/conventions.md`):
//!
//! - row 1: the passage label, `1..=M` in order along the rope;
//! - row 2: for a rope-rope crossing the label of the other passage through the same crossing,
//!   `0` for a rope-bar crossing;
//! - row 3: sign `+` if this passage is over the other element (the `+e_n` side), `-` if under;
//!   absolute value: for rope-rope `1` if this passage crosses the other from the other's left to
//!   its right, `2` if from right to left (the other's direction is the rope's direction of travel
//!   there, seen by the diagram's viewer); for rope-bar the rank of the crossing along the bar,
//!   `1` = leftmost (`-e_bar`).
//!
//! A [`PData`] is always valid once built: every constructor ([`PData::from_rows`],
//! [`PData::from_columns`], [`str::parse`], serde deserialization) validates and reports every
//! problem it finds ([`PDataErrors`]), each naming the column(s) and the reason.
//!
//! Columns and rows in error messages are numbered from 1, like the labels.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// One column of a P-data matrix: one passage of the rope through a crossing.
///
/// Only a [`PData`] guarantees that its columns are consistent with each other; a lone `Column`
/// is plain data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Column {
    /// Row 1: this passage's label, `1..=M` in order along the rope.
    pub label: u32,
    /// Row 2: the label of the other passage through the same rope-rope crossing, or `0` for a
    /// crossing with the bar.
    pub partner: u32,
    /// Row 3: `+` over / `-` under; `|attr|` is the side (1 left-to-right, 2 right-to-left) for a
    /// rope-rope crossing, the bar rank (1 = leftmost) for a rope-bar crossing. Never 0.
    pub attr: i32,
}

impl Column {
    /// Whether this passage crosses the bar (row 2 is 0). Cost: O(1).
    pub fn is_bar(&self) -> bool {
        self.partner == 0
    }

    /// Whether this passage goes over the other element (`attr > 0`). Cost: O(1).
    pub fn over(&self) -> bool {
        self.attr > 0
    }

    /// The side of a rope-rope crossing (`|attr|` 1 or 2), `None` for a rope-bar crossing or an
    /// out-of-range value in a column not taken from a valid [`PData`]. Cost: O(1).
    pub fn side(&self) -> Option<Side> {
        if self.is_bar() {
            return None;
        }
        match self.attr.unsigned_abs() {
            1 => Some(Side::LeftToRight),
            2 => Some(Side::RightToLeft),
            _ => None,
        }
    }
}

/// A valid P-data matrix (3 × M, M ≥ 1).
///
/// Built only through validation, so every method may rely on: labels `1..=M` in order;
/// partners `0` or a label that points back; paired passages have opposite signs and sides
/// {1, 2}; bar ranks are a permutation of `1..=B`; no attribute is 0.
///
/// Serialized as 3 rows of integers (`[[1,2,3,4],[4,0,0,1],[1,1,-2,-2]]`); deserialization
/// validates, so an invalid matrix is a deserialization error carrying the reasons.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(try_from = "Vec<Vec<i64>>", into = "Vec<Vec<i64>>")]
#[schemars(with = "[Vec<i64>; 3]")]
pub struct PData {
    columns: Vec<Column>,
}

/// What a cross move (§II-C) crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Crossed {
    /// The bar, at this rank along it (1 = leftmost, `-e_bar`).
    Bar {
        /// Rank of the crossing along the bar among all bar crossings of the knot.
        rank: u32,
    },
    /// An earlier passage of the rope.
    Rope {
        /// Label of the earlier passage being crossed.
        passage: u32,
        /// From which side of that passage (its direction of travel) the move crosses it.
        side: Side,
    },
}

/// The side from which a passage crosses another one, relative to the other's direction of
/// travel as seen by the diagram's viewer (`+e_n`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// From the other's left to its right (`|attr| = 1`).
    LeftToRight,
    /// From the other's right to its left (`|attr| = 2`).
    RightToLeft,
}

impl Side {
    /// The P-data absolute value of this side: 1 for left-to-right, 2 for right-to-left.
    /// Cost: O(1).
    pub fn code(self) -> u32 {
        match self {
            Side::LeftToRight => 1,
            Side::RightToLeft => 2,
        }
    }

    /// The other side. At every rope-rope crossing the two passages have opposite sides.
    /// Cost: O(1).
    pub fn opposite(self) -> Side {
        match self {
            Side::LeftToRight => Side::RightToLeft,
            Side::RightToLeft => Side::LeftToRight,
        }
    }
}

/// One cross move (§II-C): the passage that the flying end performs, over or under what.
///
/// JSON: `{"passage":4,"over":true,"crossed":{"rope":{"passage":1,"side":"right-to-left"}}}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CrossMove {
    /// Label of the passage (column) this move creates.
    pub passage: u32,
    /// `true` if the rope passes over (`+e_n` side of) the crossed element.
    pub over: bool,
    /// What is crossed, and how.
    pub crossed: Crossed,
}

/// One problem found while parsing or validating a P-data matrix.
///
/// Columns and rows are numbered from 1; `position` is a 1-based character number in the
/// parsed text.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PDataError {
    /// The text is not a matrix of integers `[[..],[..],[..]]`.
    #[error("at character {position}: expected {expected}, found {}", describe_found(*.found))]
    Syntax {
        /// 1-based character number where the problem is.
        position: usize,
        /// What the parser expected there.
        expected: &'static str,
        /// What it found (`None` = end of text).
        found: Option<char>,
    },
    /// An integer literal does not fit in 64 bits.
    #[error("at character {position}: integer does not fit in a 64-bit signed integer")]
    IntegerOutOfRange {
        /// 1-based character number where the integer starts.
        position: usize,
    },
    /// The matrix does not have exactly 3 rows.
    #[error("a P-data matrix has 3 rows, found {rows}")]
    RowCount {
        /// Number of rows found.
        rows: usize,
    },
    /// A row's length differs from row 1's.
    #[error("row {row} has {len} entries, but row 1 has {expected}: the matrix must be 3 x M")]
    RowLength {
        /// The 1-based row number.
        row: usize,
        /// Its length.
        len: usize,
        /// Row 1's length.
        expected: usize,
    },
    /// The matrix has no columns.
    #[error("a P-data matrix needs at least one column (M >= 1)")]
    Empty,
    /// More columns than labels can count.
    #[error("{columns} columns are more than a P-data matrix can hold ({max} at most)")]
    TooManyColumns {
        /// Number of columns found.
        columns: usize,
        /// Maximum supported.
        max: usize,
    },
    /// Row 1 is not `1..=M` in order.
    #[error(
        "column {column}: label (row 1) is {found}, expected {column} (labels are 1..M in order)"
    )]
    LabelMismatch {
        /// The 1-based column number.
        column: usize,
        /// The label found.
        found: i64,
    },
    /// Row 2 is neither 0 nor a label.
    #[error(
        "column {column}: partner (row 2) is {partner}, must be 0 (bar) or a label 1..{columns}"
    )]
    PartnerOutOfRange {
        /// The 1-based column number.
        column: usize,
        /// The partner found.
        partner: i64,
        /// Number of columns M.
        columns: usize,
    },
    /// A passage names itself as its partner.
    #[error("column {column}: passage is paired with itself (row 2 = {column})")]
    SelfPaired {
        /// The 1-based column number.
        column: usize,
    },
    /// The partner does not point back.
    #[error(
        "column {column}: partner {partner} does not point back (column {partner} has partner {partner_of_partner})"
    )]
    PartnerNotReciprocal {
        /// The 1-based column number.
        column: usize,
        /// Its partner.
        partner: usize,
        /// The partner's partner (should be `column`).
        partner_of_partner: i64,
    },
    /// Row 3 is 0.
    #[error("column {column}: attribute (row 3) is 0; it must be +/- a side or a bar rank")]
    AttrZero {
        /// The 1-based column number.
        column: usize,
    },
    /// A rope-rope passage has `|attr|` other than 1 or 2.
    #[error(
        "column {column}: rope-rope attribute (row 3) is {attr}; its absolute value must be 1 (left to right) or 2 (right to left)"
    )]
    RopeSideOutOfRange {
        /// The 1-based column number.
        column: usize,
        /// The attribute found.
        attr: i64,
    },
    /// Both passages of a crossing are over, or both under.
    #[error(
        "columns {column} and {partner}: paired signs are not opposite ({attr} and {partner_attr}); one passage is over, the other under"
    )]
    PairedSignsNotOpposite {
        /// The 1-based column number (the smaller of the two).
        column: usize,
        /// Its partner.
        partner: usize,
        /// This column's attribute.
        attr: i64,
        /// The partner's attribute.
        partner_attr: i64,
    },
    /// Both passages of a crossing have the same side.
    #[error(
        "columns {column} and {partner}: paired sides are both {side}; they must be 1 and 2 (if one crosses the other from its left, the other crosses it from its right)"
    )]
    PairedSidesNotComplementary {
        /// The 1-based column number (the smaller of the two).
        column: usize,
        /// Its partner.
        partner: usize,
        /// The side value both have.
        side: u64,
    },
    /// A bar rank exceeds the number of bar crossings.
    #[error(
        "column {column}: bar rank {rank} is out of range; with {bar_crossings} bar crossings the ranks are a permutation of 1..{bar_crossings}"
    )]
    BarRankOutOfRange {
        /// The 1-based column number.
        column: usize,
        /// The absolute value of the attribute.
        rank: u64,
        /// Number of bar crossings B.
        bar_crossings: usize,
    },
    /// Two bar crossings have the same rank.
    #[error("column {column}: bar rank {rank} is already used by column {first_column}")]
    BarRankDuplicate {
        /// The 1-based column number repeating the rank.
        column: usize,
        /// The first column with this rank.
        first_column: usize,
        /// The repeated rank.
        rank: u64,
    },
    /// A rank in `1..=B` is not used by any bar crossing.
    #[error(
        "bar rank {rank} is missing: with {bar_crossings} bar crossings the ranks are a permutation of 1..{bar_crossings}"
    )]
    BarRankMissing {
        /// The missing rank.
        rank: usize,
        /// Number of bar crossings B.
        bar_crossings: usize,
    },
}

fn describe_found(found: Option<char>) -> String {
    match found {
        Some(c) => format!("{c:?}"),
        None => "the end of the text".to_owned(),
    }
}

/// Every problem found in one P-data matrix (never empty when returned as an error).
///
/// `Display` prints one problem per line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PDataErrors(pub Vec<PDataError>);

impl fmt::Display for PDataErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("invalid P-data");
        }
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for PDataErrors {}

impl From<PDataError> for PDataErrors {
    fn from(e: PDataError) -> Self {
        PDataErrors(vec![e])
    }
}

/// Largest supported number of columns: labels and ranks must fit in `u32` and `i32`.
const MAX_COLUMNS: usize = i32::MAX as usize;

/// Validates columns given as `(label, partner, attr)` triples read through `get(index)` for
/// `index in 0..m`; returns every problem found (empty = valid).
fn validate(m: usize, get: impl Fn(usize) -> (i64, i64, i64)) -> Vec<PDataError> {
    let mut errors = Vec::new();
    if m == 0 {
        errors.push(PDataError::Empty);
        return errors;
    }
    if m > MAX_COLUMNS {
        errors.push(PDataError::TooManyColumns {
            columns: m,
            max: MAX_COLUMNS,
        });
        return errors;
    }
    // Partner of column index i as a 0-based index, when it is a valid label.
    let partner_index = |p: i64| -> Option<usize> {
        usize::try_from(p)
            .ok()
            .filter(|&p| p >= 1 && p <= m)
            .map(|p| p - 1)
    };
    let mut bar_count = 0usize;
    for i in 0..m {
        let column = i + 1;
        let (label, partner, attr) = get(i);
        if i64::try_from(column).ok() != Some(label) {
            errors.push(PDataError::LabelMismatch {
                column,
                found: label,
            });
        }
        if attr == 0 {
            errors.push(PDataError::AttrZero { column });
        }
        if partner == 0 {
            bar_count += 1;
            continue;
        }
        if attr != 0 && attr.unsigned_abs() > 2 {
            errors.push(PDataError::RopeSideOutOfRange { column, attr });
        }
        let Some(j) = partner_index(partner) else {
            errors.push(PDataError::PartnerOutOfRange {
                column,
                partner,
                columns: m,
            });
            continue;
        };
        if j == i {
            errors.push(PDataError::SelfPaired { column });
            continue;
        }
        let (_, back, partner_attr) = get(j);
        if partner_index(back) != Some(i) {
            errors.push(PDataError::PartnerNotReciprocal {
                column,
                partner: j + 1,
                partner_of_partner: back,
            });
            continue;
        }
        if i < j {
            if attr != 0 && partner_attr != 0 && (attr > 0) == (partner_attr > 0) {
                errors.push(PDataError::PairedSignsNotOpposite {
                    column,
                    partner: j + 1,
                    attr,
                    partner_attr,
                });
            }
            let (a, b) = (attr.unsigned_abs(), partner_attr.unsigned_abs());
            if (1..=2).contains(&a) && a == b {
                errors.push(PDataError::PairedSidesNotComplementary {
                    column,
                    partner: j + 1,
                    side: a,
                });
            }
        }
    }
    // Bar ranks must be a permutation of 1..=B.
    let mut first_with_rank: Vec<usize> = vec![0; bar_count];
    for i in 0..m {
        let (_, partner, attr) = get(i);
        if partner != 0 || attr == 0 {
            continue;
        }
        let column = i + 1;
        let rank = attr.unsigned_abs();
        let slot = usize::try_from(rank)
            .ok()
            .and_then(|r| r.checked_sub(1))
            .and_then(|r| first_with_rank.get_mut(r));
        match slot {
            None => errors.push(PDataError::BarRankOutOfRange {
                column,
                rank,
                bar_crossings: bar_count,
            }),
            Some(first) if *first != 0 => errors.push(PDataError::BarRankDuplicate {
                column,
                first_column: *first,
                rank,
            }),
            Some(first) => *first = column,
        }
    }
    let any_rank_problem = errors.iter().any(|e| {
        matches!(
            e,
            PDataError::BarRankOutOfRange { .. } | PDataError::BarRankDuplicate { .. }
        )
    });
    if any_rank_problem {
        for (r, first) in first_with_rank.iter().enumerate() {
            if *first == 0 {
                errors.push(PDataError::BarRankMissing {
                    rank: r + 1,
                    bar_crossings: bar_count,
                });
            }
        }
    }
    errors
}

impl PData {
    /// Builds a P-data matrix from its 3 rows, validating everything.
    ///
    /// Why: the entry point for matrices from users, designs and the knot library.
    /// Arguments: `rows` — exactly 3 rows of equal length M ≥ 1 (labels, partners, attributes).
    /// Returns the matrix, or every problem found (shape problems stop the column checks).
    /// Cost: O(M) time, O(M) memory; never panics, whatever the values.
    pub fn from_rows(rows: &[Vec<i64>]) -> Result<PData, PDataErrors> {
        let [labels, partners, attrs] = rows else {
            return Err(PDataError::RowCount { rows: rows.len() }.into());
        };
        let m = labels.len();
        let mut errors = Vec::new();
        for (row, r) in [(2, partners), (3, attrs)] {
            if r.len() != m {
                errors.push(PDataError::RowLength {
                    row,
                    len: r.len(),
                    expected: m,
                });
            }
        }
        if !errors.is_empty() {
            return Err(PDataErrors(errors));
        }
        let get = |i: usize| {
            (
                labels.get(i).copied().unwrap_or(0),
                partners.get(i).copied().unwrap_or(0),
                attrs.get(i).copied().unwrap_or(0),
            )
        };
        let errors = validate(m, get);
        if !errors.is_empty() {
            return Err(PDataErrors(errors));
        }
        Self::build(m, get)
    }

    /// Builds a P-data matrix from its columns, validating everything (as [`Self::from_rows`]).
    ///
    /// Arguments: `columns` in label order. Returns the matrix or every problem found.
    /// Cost: O(M).
    pub fn from_columns(columns: Vec<Column>) -> Result<PData, PDataErrors> {
        let errors = validate(columns.len(), |i| {
            columns.get(i).map_or((0, 0, 0), |c| {
                (i64::from(c.label), i64::from(c.partner), i64::from(c.attr))
            })
        });
        if errors.is_empty() {
            Ok(PData { columns })
        } else {
            Err(PDataErrors(errors))
        }
    }

    /// Wraps columns already known to be valid (built by this crate's own algorithms).
    pub(crate) fn from_valid_columns(columns: Vec<Column>) -> PData {
        debug_assert!(
            PData::from_columns(columns.clone()).is_ok(),
            "internal P-data construction produced an invalid matrix: {columns:?}"
        );
        PData { columns }
    }

    /// Converts validated triples into columns (conversions cannot fail after validation, but
    /// are checked anyway so that nothing can panic).
    fn build(m: usize, get: impl Fn(usize) -> (i64, i64, i64)) -> Result<PData, PDataErrors> {
        let mut columns = Vec::with_capacity(m);
        for i in 0..m {
            let (label, partner, attr) = get(i);
            let too_many = || PDataError::TooManyColumns {
                columns: m,
                max: MAX_COLUMNS,
            };
            columns.push(Column {
                label: u32::try_from(label).map_err(|_| too_many())?,
                partner: u32::try_from(partner).map_err(|_| too_many())?,
                attr: i32::try_from(attr).map_err(|_| too_many())?,
            });
        }
        Ok(PData { columns })
    }

    /// The three rows (labels, partners, attributes) as integers.
    ///
    /// Why: serialization, display and interchange. Cost: O(M), three allocations.
    pub fn rows(&self) -> [Vec<i64>; 3] {
        [
            self.columns.iter().map(|c| i64::from(c.label)).collect(),
            self.columns.iter().map(|c| i64::from(c.partner)).collect(),
            self.columns.iter().map(|c| i64::from(c.attr)).collect(),
        ]
    }

    /// The columns in label order (column `k` has label `k + 1`). Cost: O(1).
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The number of columns M (passages through crossings), always ≥ 1. Cost: O(1).
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Always `false`: a valid P-data matrix has at least one column. Cost: O(1).
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// The number B of rope-bar crossings (columns with partner 0). Cost: O(M).
    pub fn bar_crossings(&self) -> usize {
        self.columns.iter().filter(|c| c.is_bar()).count()
    }

    /// The number of rope-rope crossings (each has two columns). Cost: O(M).
    pub fn rope_crossings(&self) -> usize {
        (self.len() - self.bar_crossings()) / 2
    }

    /// The sequence of cross moves (§II-C) that ties this knot.
    ///
    /// Why: a flying machine realizes a knot as cross moves; each adds one column at the end.
    /// Drops every column whose partner label is larger than its own (the first passage through
    /// a rope-rope crossing, which only becomes a crossing later); what remains, in order, are the
    /// moves. Returns M − (number of rope-rope crossings) moves. Cost: O(M).
    pub fn cross_moves(&self) -> Vec<CrossMove> {
        self.columns
            .iter()
            .filter(|c| c.partner < c.label)
            .map(|c| CrossMove {
                passage: c.label,
                over: c.over(),
                crossed: if c.is_bar() {
                    Crossed::Bar {
                        rank: c.attr.unsigned_abs(),
                    }
                } else {
                    Crossed::Rope {
                        passage: c.partner,
                        side: if c.attr.unsigned_abs() == 1 {
                            Side::LeftToRight
                        } else {
                            Side::RightToLeft
                        },
                    }
                },
            })
            .collect()
    }

    /// The diagram of the rope up to and including passage `last_label`.
    ///
    /// Why: a search that builds a knot move by move compares its partial diagram with the
    /// target's prefixes. Keeps the columns with label ≤ `last_label` whose partner is 0 or
    /// ≤ `last_label` (crossings with later rope disappear), relabels them 1..K in order
    /// (partners remapped) and re-ranks the bar crossings 1..B' keeping their order along the bar.
    /// `last_label ≥ M` gives the whole matrix. Returns `None` if no column remains.
    /// Cost: O(M log M).
    pub fn prefix(&self, last_label: u32) -> Option<PData> {
        self.retain(|c| c.label <= last_label && c.partner <= last_label)
    }

    /// The sub-diagram of the columns `keep` accepts (whose partners must be kept too):
    /// relabelled 1..K in order, partners remapped, bar ranks re-ranked keeping their order.
    fn retain(&self, keep: impl Fn(&Column) -> bool) -> Option<PData> {
        // new_label[old label] for kept columns (0 = dropped); index 0 unused.
        let mut new_label = vec![0u32; self.columns.len() + 1];
        let mut columns: Vec<Column> = Vec::new();
        for c in self.columns.iter().filter(|c| keep(c)) {
            let label = u32::try_from(columns.len() + 1).ok()?;
            if let Some(slot) = usize::try_from(c.label)
                .ok()
                .and_then(|l| new_label.get_mut(l))
            {
                *slot = label;
            }
            columns.push(Column { label, ..*c });
        }
        if columns.is_empty() {
            return None;
        }
        for c in &mut columns {
            if c.partner != 0 {
                c.partner = usize::try_from(c.partner)
                    .ok()
                    .and_then(|p| new_label.get(p).copied())
                    .unwrap_or(0);
            }
        }
        let mut bars: Vec<(u32, usize)> = columns
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_bar())
            .map(|(i, c)| (c.attr.unsigned_abs(), i))
            .collect();
        bars.sort_unstable();
        for (rank, &(_, i)) in bars.iter().enumerate() {
            if let (Some(c), Ok(rank)) = (columns.get_mut(i), i32::try_from(rank + 1)) {
                c.attr = if c.attr > 0 { rank } else { -rank };
            }
        }
        Some(PData::from_valid_columns(columns))
    }
}

impl fmt::Display for PData {
    /// Prints `[[1,2,3,4],[4,0,0,1],[1,1,-2,-2]]` (no spaces); [`FromStr`] reads it back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (r, row) in self.rows().iter().enumerate() {
            if r > 0 {
                f.write_str(",")?;
            }
            f.write_str("[")?;
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    f.write_str(",")?;
                }
                write!(f, "{v}")?;
            }
            f.write_str("]")?;
        }
        f.write_str("]")
    }
}

impl FromStr for PData {
    type Err = PDataErrors;

    /// Parses `[[1,2],[0,0],[1,-2]]` (JSON-like; whitespace anywhere between tokens), then
    /// validates as [`PData::from_rows`]. Syntax errors name the character position and what was
    /// expected. Cost: O(length of the text).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let rows = Parser { s, pos: 0 }.matrix()?;
        PData::from_rows(&rows)
    }
}

impl TryFrom<Vec<Vec<i64>>> for PData {
    type Error = PDataErrors;

    /// Validates rows as [`PData::from_rows`] (used by serde deserialization).
    fn try_from(rows: Vec<Vec<i64>>) -> Result<Self, Self::Error> {
        PData::from_rows(&rows)
    }
}

impl From<PData> for Vec<Vec<i64>> {
    /// The three rows (used by serde serialization).
    fn from(p: PData) -> Self {
        p.rows().into()
    }
}

/// A small recursive-descent parser over ASCII tokens of a `&str`.
struct Parser<'a> {
    s: &'a str,
    /// Byte offset; always on a char boundary (only ASCII bytes are consumed).
    pos: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.as_bytes().get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    /// 1-based character number of byte offset `at`.
    fn char_position(&self, at: usize) -> usize {
        self.s.get(..at).map_or(at, |p| p.chars().count()) + 1
    }

    fn error(&self, expected: &'static str) -> PDataError {
        PDataError::Syntax {
            position: self.char_position(self.pos),
            expected,
            found: self.s.get(self.pos..).and_then(|r| r.chars().next()),
        }
    }

    fn expect(&mut self, byte: u8, expected: &'static str) -> Result<(), PDataError> {
        self.skip_ws();
        if self.peek() == Some(byte) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.error(expected))
        }
    }

    fn matrix(mut self) -> Result<Vec<Vec<i64>>, PDataError> {
        self.expect(b'[', "'[' opening the matrix")?;
        let mut rows = Vec::new();
        self.skip_ws();
        if self.peek() == Some(b']') {
            self.pos += 1;
        } else {
            loop {
                rows.push(self.row()?);
                self.skip_ws();
                match self.peek() {
                    Some(b',') => self.pos += 1,
                    Some(b']') => {
                        self.pos += 1;
                        break;
                    }
                    _ => return Err(self.error("',' or ']' after a row")),
                }
            }
        }
        self.skip_ws();
        if self.pos < self.s.len() {
            return Err(self.error("the end of the text after the matrix"));
        }
        Ok(rows)
    }

    fn row(&mut self) -> Result<Vec<i64>, PDataError> {
        self.expect(b'[', "'[' opening a row")?;
        let mut row = Vec::new();
        self.skip_ws();
        if self.peek() == Some(b']') {
            self.pos += 1;
            return Ok(row);
        }
        loop {
            row.push(self.integer()?);
            self.skip_ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b']') => {
                    self.pos += 1;
                    return Ok(row);
                }
                _ => return Err(self.error("',' or ']' after an integer")),
            }
        }
    }

    fn integer(&mut self) -> Result<i64, PDataError> {
        self.skip_ws();
        let start = self.pos;
        let negative = self.peek() == Some(b'-');
        if negative {
            self.pos += 1;
        }
        if !matches!(self.peek(), Some(b'0'..=b'9')) {
            return Err(self.error(if negative {
                "a digit after '-'"
            } else {
                "an integer"
            }));
        }
        // Accumulate negatively so that i64::MIN is representable.
        let mut value: Option<i64> = Some(0);
        while let Some(d @ b'0'..=b'9') = self.peek() {
            self.pos += 1;
            value = value
                .and_then(|v| v.checked_mul(10))
                .and_then(|v| v.checked_sub(i64::from(d - b'0')));
        }
        let value = if negative {
            value
        } else {
            value.and_then(i64::checked_neg)
        };
        value.ok_or(PDataError::IntegerOutOfRange {
            position: self.char_position(start),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HALF_HITCH: &str = "[[1,2,3,4],[4,0,0,1],[1,1,-2,-2]]";
    const MUNTER: &str = "[[1,2,3,4,5],[4,0,0,1,0],[-1,2,-3,2,-1]]";
    const ROUND_TURN: &str = "[[1,2,3,4],[0,0,0,0],[1,-2,3,-4]]";
    const CLOVE: &str = "[[1,2,3,4,5,6,7,8],[4,0,0,1,8,0,0,5],[-1,3,-4,2,1,1,-2,-2]]";

    fn parse(s: &str) -> PData {
        match s.parse::<PData>() {
            Ok(p) => p,
            Err(e) => panic!("{s} should parse: {e}"),
        }
    }

    fn errors(s: &str) -> Vec<PDataError> {
        match s.parse::<PData>() {
            Ok(p) => panic!("{s} should be rejected, got {p}"),
            Err(e) => e.0,
        }
    }

    #[test]
    fn brief_examples_validate_and_print_back() {
        for s in ["[[1],[0],[1]]", HALF_HITCH, MUNTER, ROUND_TURN, CLOVE] {
            assert_eq!(parse(s).to_string(), s);
        }
        assert_eq!(parse(CLOVE).bar_crossings(), 4);
        assert_eq!(parse(CLOVE).rope_crossings(), 2);
    }

    #[test]
    fn whitespace_tolerated() {
        let p = parse(" [ [1 , 2] ,\n[0,0]\t,[ 1,-2 ] ] ");
        assert_eq!(p.to_string(), "[[1,2],[0,0],[1,-2]]");
    }

    #[test]
    fn munter_cross_moves() {
        let moves = parse(MUNTER).cross_moves();
        let bar = |passage, over, rank| CrossMove {
            passage,
            over,
            crossed: Crossed::Bar { rank },
        };
        assert_eq!(
            moves,
            vec![
                bar(2, true, 2),
                bar(3, false, 3),
                CrossMove {
                    passage: 4,
                    over: true,
                    crossed: Crossed::Rope {
                        passage: 1,
                        side: Side::RightToLeft
                    }
                },
                bar(5, false, 1),
            ]
        );
        let json = serde_json::to_string(&moves[2]).unwrap_or_default();
        assert_eq!(
            json,
            r#"{"passage":4,"over":true,"crossed":{"rope":{"passage":1,"side":"right-to-left"}}}"#
        );
        assert_eq!(
            serde_json::to_string(&moves[0]).unwrap_or_default(),
            r#"{"passage":2,"over":true,"crossed":{"bar":{"rank":2}}}"#
        );
    }

    #[test]
    fn prefixes() {
        let m = parse(MUNTER);
        assert_eq!(m.prefix(0), None);
        // Passage 1 alone: its partner 4 is later, nothing remains.
        assert_eq!(m.prefix(1), None);
        assert_eq!(
            m.prefix(2).map(|p| p.to_string()),
            Some("[[1],[0],[1]]".into())
        );
        assert_eq!(
            m.prefix(3).map(|p| p.to_string()),
            Some("[[1,2],[0,0],[1,-2]]".into())
        );
        assert_eq!(
            m.prefix(4).map(|p| p.to_string()),
            Some("[[1,2,3,4],[4,0,0,1],[-1,1,-2,2]]".into())
        );
        assert_eq!(m.prefix(5).as_ref(), Some(&m));
        assert_eq!(m.prefix(u32::MAX).as_ref(), Some(&m));
        let c = parse(CLOVE);
        assert_eq!(
            c.prefix(6).map(|p| p.to_string()),
            Some("[[1,2,3,4,5],[4,0,0,1,0],[-1,2,-3,2,1]]".into())
        );
    }

    #[test]
    fn serde_round_trip_and_validation() {
        let p = parse(CLOVE);
        let json = serde_json::to_string(&p).unwrap_or_default();
        assert_eq!(json, CLOVE);
        let back: PData = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, p);
        let err = serde_json::from_str::<PData>("[[1,2],[2,2],[1,-2]]")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("column 2: passage is paired with itself"),
            "{err}"
        );
        let schema = serde_json::to_value(schemars::schema_for!(PData)).unwrap_or_default();
        assert_eq!(schema["type"], "array");
        assert_eq!(schema["minItems"], 3);
        assert_eq!(schema["maxItems"], 3);
        assert_eq!(schema["items"]["items"]["type"], "integer");
    }

    #[test]
    fn every_reason_is_named() {
        use PDataError as E;
        assert_eq!(errors("[[1],[0]]"), vec![E::RowCount { rows: 2 }]);
        assert_eq!(
            errors("[[1,2],[0],[1,2,3]]"),
            vec![
                E::RowLength {
                    row: 2,
                    len: 1,
                    expected: 2
                },
                E::RowLength {
                    row: 3,
                    len: 3,
                    expected: 2
                }
            ]
        );
        assert_eq!(errors("[[],[],[]]"), vec![E::Empty]);
        assert_eq!(
            errors("[[2],[0],[1]]"),
            vec![E::LabelMismatch {
                column: 1,
                found: 2
            }]
        );
        assert_eq!(
            errors("[[1],[5],[1]]"),
            vec![E::PartnerOutOfRange {
                column: 1,
                partner: 5,
                columns: 1
            }]
        );
        assert_eq!(
            errors("[[1,2],[0,2],[1,1]]"),
            vec![E::SelfPaired { column: 2 }]
        );
        assert_eq!(
            errors("[[1,2,3],[2,0,0],[1,1,2]]"),
            vec![E::PartnerNotReciprocal {
                column: 1,
                partner: 2,
                partner_of_partner: 0
            }]
        );
        assert_eq!(
            errors("[[1,2],[2,1],[1,2]]"),
            vec![E::PairedSignsNotOpposite {
                column: 1,
                partner: 2,
                attr: 1,
                partner_attr: 2
            }]
        );
        assert_eq!(
            errors("[[1,2],[2,1],[1,-1]]"),
            vec![E::PairedSidesNotComplementary {
                column: 1,
                partner: 2,
                side: 1
            }]
        );
        assert_eq!(
            errors("[[1,2],[2,1],[3,-1]]"),
            vec![E::RopeSideOutOfRange { column: 1, attr: 3 }]
        );
        assert_eq!(errors("[[1],[0],[0]]"), vec![E::AttrZero { column: 1 }]);
        assert_eq!(
            errors("[[1,2],[0,0],[1,-1]]"),
            vec![
                E::BarRankDuplicate {
                    column: 2,
                    first_column: 1,
                    rank: 1
                },
                E::BarRankMissing {
                    rank: 2,
                    bar_crossings: 2
                }
            ]
        );
        assert_eq!(
            errors("[[1],[0],[-9223372036854775808]]"),
            vec![
                E::BarRankOutOfRange {
                    column: 1,
                    rank: 9223372036854775808,
                    bar_crossings: 1
                },
                E::BarRankMissing {
                    rank: 1,
                    bar_crossings: 1
                }
            ]
        );
        // All problems at once, each naming its column.
        let many = errors("[[1,3,3],[9,0,0],[0,5,1]]");
        assert_eq!(many.len(), 5, "{many:?}");
    }

    #[test]
    fn syntax_errors_name_position() {
        let e = errors("[[1,2],[0,0],[1,x]]");
        assert_eq!(
            e,
            vec![PDataError::Syntax {
                position: 17,
                expected: "an integer",
                found: Some('x')
            }]
        );
        assert_eq!(
            e[0].to_string(),
            "at character 17: expected an integer, found 'x'"
        );
        let e = errors("[[1],[0],[1]");
        assert!(e[0].to_string().contains("found the end of the text"));
        let e = errors("[[1],[0],[99999999999999999999]]");
        assert_eq!(e, vec![PDataError::IntegerOutOfRange { position: 11 }]);
        let e = errors("[[1],[0],[1]] x");
        assert!(matches!(e[0], PDataError::Syntax { position: 15, .. }));
        let e = errors("[[1],[0],[1,]]");
        assert!(matches!(e[0], PDataError::Syntax { position: 13, .. }));
        let e = errors("[[é]]");
        assert_eq!(
            e[0].to_string(),
            "at character 3: expected an integer, found 'é'"
        );
    }
}
