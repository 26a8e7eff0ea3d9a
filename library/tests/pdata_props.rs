//! Property tests of the P-data parser and validator.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::knot::pdata::{PData, PDataErrors};
use proptest::collection::vec;
use proptest::prelude::*;

/// Every rejection carries at least one problem, and every problem says something.
fn check_errors(e: &PDataErrors) -> Result<(), TestCaseError> {
    prop_assert!(!e.0.is_empty(), "an error without problems");
    for problem in &e.0 {
        prop_assert!(
            !problem.to_string().trim().is_empty(),
            "{problem:?} has no message"
        );
    }
    prop_assert_eq!(e.to_string().lines().count(), e.0.len());
    Ok(())
}

/// A random valid P-data matrix of 1..=12 columns: random pairing of passages, signs, sides and
/// a random bar-rank permutation.
fn valid_rows() -> impl Strategy<Value = Vec<Vec<i64>>> {
    (1usize..=12)
        .prop_flat_map(|m| {
            (
                Just(m),
                0..=m / 2,
                vec(any::<u64>(), m),
                vec(any::<u64>(), m),
                vec(any::<bool>(), m),
                vec(any::<bool>(), m),
            )
        })
        .prop_map(|(m, pairs, keys, rank_keys, signs, sides)| {
            let mut order: Vec<usize> = (0..m).collect();
            order.sort_by_key(|&i| (keys[i], i));
            let mut partner = vec![0i64; m];
            let mut attr = vec![0i64; m];
            for p in 0..pairs {
                let (a, b) = (order[2 * p], order[2 * p + 1]);
                partner[a] = b as i64 + 1;
                partner[b] = a as i64 + 1;
                let sign = if signs[a] { 1 } else { -1 };
                let side = if sides[a] { 1 } else { 2 };
                attr[a] = sign * side;
                attr[b] = -sign * (3 - side);
            }
            let mut bars: Vec<usize> = order[2 * pairs..].to_vec();
            bars.sort_by_key(|&i| (rank_keys[i], i));
            for (r, &i) in bars.iter().enumerate() {
                attr[i] = if signs[i] { 1 } else { -1 } * (r as i64 + 1);
            }
            vec![(1..=m as i64).collect(), partner, attr]
        })
}

/// Integers likely to hit edge cases: small values, the extremes, anything.
fn any_entry() -> impl Strategy<Value = i64> {
    prop_oneof![
        4 => -4i64..=9,
        1 => Just(i64::MIN),
        1 => Just(i64::MAX),
        1 => any::<i64>(),
    ]
}

/// Renders rows as text with the given whitespace between tokens.
fn render(rows: &[Vec<i64>], ws: &str) -> String {
    let rows: Vec<String> = rows
        .iter()
        .map(|r| {
            let items: Vec<String> = r.iter().map(i64::to_string).collect();
            format!("[{ws}{}{ws}]", items.join(&format!("{ws},{ws}")))
        })
        .collect();
    format!("{ws}[{ws}{}{ws}]{ws}", rows.join(&format!("{ws},{ws}")))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_strings_never_panic(s in any::<String>()) {
        if let Err(e) = s.parse::<PData>() {
            check_errors(&e)?;
        }
    }

    #[test]
    fn matrix_like_strings_never_panic(s in r"[\[\]0-9, \-\n]{0,40}") {
        match s.parse::<PData>() {
            Err(e) => check_errors(&e)?,
            Ok(p) => prop_assert_eq!(p.to_string().parse::<PData>().ok(), Some(p)),
        }
    }

    #[test]
    fn arbitrary_matrices_never_panic(
        rows in vec(vec(any_entry(), 0..8), 0..5),
        ws in prop_oneof![Just(""), Just(" "), Just("\n\t")],
    ) {
        let direct = PData::from_rows(&rows);
        if let Err(e) = &direct {
            check_errors(e)?;
        }
        // Text goes through the same validation.
        let parsed = render(&rows, ws).parse::<PData>();
        prop_assert_eq!(parsed, direct.clone());
        // And so does serde.
        let json = serde_json::to_string(&rows).unwrap_or_default();
        let from_json = serde_json::from_str::<PData>(&json);
        prop_assert_eq!(from_json.is_ok(), direct.is_ok());
    }

    #[test]
    fn mutated_valid_matrices_never_panic(
        rows in valid_rows(),
        row in 0usize..3,
        col in any::<prop::sample::Index>(),
        value in any_entry(),
    ) {
        let mut rows = rows;
        let c = col.index(rows[row].len());
        rows[row][c] = value;
        match PData::from_rows(&rows) {
            Err(e) => check_errors(&e)?,
            Ok(p) => prop_assert_eq!(p.rows().to_vec(), rows),
        }
    }

    #[test]
    fn valid_matrices_round_trip_and_behave(rows in valid_rows()) {
        let p = PData::from_rows(&rows).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(p.rows().to_vec(), rows.clone());
        // Display / FromStr.
        let text = p.to_string();
        prop_assert_eq!(text.parse::<PData>(), Ok(p.clone()));
        prop_assert_eq!(render(&rows, " \n").parse::<PData>(), Ok(p.clone()));
        // Serde JSON.
        let json = serde_json::to_string(&p).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&json, &text);
        let back: PData =
            serde_json::from_str(&json).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&back, &p);
        // Cross moves: one per column, minus the first passage of each rope-rope crossing.
        let m = p.len();
        let pairs = rows[1].iter().filter(|&&q| q != 0).count() / 2;
        let moves = p.cross_moves();
        prop_assert_eq!(moves.len(), m - pairs);
        let moves_json =
            serde_json::to_string(&moves).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let moves_back: Vec<flyknot::knot::pdata::CrossMove> = serde_json::from_str(&moves_json)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(moves_back, moves);
        // Prefixes: the whole matrix, and every prefix is itself valid and shorter.
        prop_assert_eq!(p.prefix(m as u32), Some(p.clone()));
        prop_assert_eq!(p.prefix(u32::MAX), Some(p.clone()));
        prop_assert_eq!(p.prefix(0), None);
        for k in 1..=m as u32 {
            if let Some(q) = p.prefix(k) {
                prop_assert!(q.len() <= k as usize);
                prop_assert_eq!(PData::from_rows(&q.rows()), Ok(q.clone()));
                // A prefix of a prefix is a prefix.
                prop_assert_eq!(q.prefix(q.len() as u32), Some(q.clone()));
            }
        }
        prop_assert_eq!(PData::from_columns(p.columns().to_vec()), Ok(p.clone()));
    }
}
