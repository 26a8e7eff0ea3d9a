//! Fuzzing what comes from outside: a million mutated design texts through the design parser,
//! a million mutated frames through the live protocol's decoder (and every edit that decodes
//! applied to a design). Nothing may panic; every answer is a value or an error.
//!
//! The mutations are those of a byte-level fuzzer (cargo fuzz style), seeded and repeatable:
//! byte flips to characters that matter to JSON and to numbers, deletions, duplications,
//! truncations, and insertions of hostile tokens (huge, tiny and non-finite numbers, nesting,
//! wrong types), applied 1 to 6 at a time to valid inputs.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::Design;
use flyknot::design::edit::{Edit, LearnTrial};
use flyknot::output::wire::{self, ClientMsg};

const MUNTER: &str = include_str!("../../designs/munter-hitch-experiment.json");
const CANOPY: &str = include_str!("../../designs/canopy.json");

/// Inputs per fuzzer.
const CASES: usize = 1_000_000;

/// xorshift64*: small, fast, repeatable.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Characters a flip picks from: JSON's structure, numbers and their signs and exponents.
const ALPHABET: &[u8] = b"{}[]\",:0123456789-+.eE tfnul\\x\n";

/// Tokens an insertion picks from.
const TOKENS: &[&str] = &[
    "1e309",
    "-1e309",
    "1e-400",
    "NaN",
    "-0",
    "null",
    "[]",
    "{}",
    "\"\"",
    "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",
    "18446744073709551616",
    "-9223372036854775809",
    "0.000000000000000000000000000001",
    "1e22",
    "\"\\u0000\"",
    "\"\\ud800\"",
    "true",
    ",",
    "\"knots\":[]",
    "\"from\":[0,0,0]",
];

/// `base` with 1 to 6 mutations.
fn mutate(base: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut out = base.to_vec();
    for _ in 0..=rng.below(6) {
        let at = rng.below(out.len() + 1);
        match rng.below(5) {
            0 => {
                if let Some(b) = out.get_mut(at) {
                    *b = ALPHABET[rng.below(ALPHABET.len())];
                }
            }
            1 => {
                let end = (at + 1 + rng.below(8)).min(out.len());
                out.drain(at.min(end)..end);
            }
            2 => {
                let token = TOKENS[rng.below(TOKENS.len())].as_bytes();
                out.splice(at..at, token.iter().copied());
            }
            3 => {
                let end = (at + 1 + rng.below(32)).min(out.len());
                let piece: Vec<u8> = out.get(at..end).unwrap_or_default().to_vec();
                out.splice(at..at, piece);
            }
            _ => out.truncate(at),
        }
    }
    out
}

#[test]
fn the_design_parser_answers_every_mutated_text_without_panicking() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut valid, mut planned) = (0, 0);
    for i in 0..CASES {
        let base = if i % 2 == 0 { MUNTER } else { CANOPY };
        let bytes = mutate(base.as_bytes(), &mut rng);
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(design) = Design::from_json(&text) {
            valid += 1;
            // A valid design is planned too (a few hundred of them): the planner takes
            // whatever the parser lets through.
            if planned < 200 {
                planned += 1;
                let _ = flyknot::plan(&design);
            }
        }
    }
    // The mutations reach past the parser into the validation, not just JSON errors.
    assert!(valid > 0 && valid < CASES, "{valid} valid of {CASES}");
}

#[test]
fn the_live_decoder_answers_every_mutated_frame_without_panicking() {
    let design = Design::from_json(MUNTER).unwrap();
    let knot = design.knots[1].clone();
    let mut bar = design.bars[1].clone();
    let messages = [
        ClientMsg::Name("viewer".into()),
        ClientMsg::Edit {
            seq: 7,
            base: "rev".into(),
            edit: Edit::MoveBar {
                id: bar.id.clone(),
                from: bar.from,
                to: bar.to,
            },
        },
        ClientMsg::Edit {
            seq: 8,
            base: "rev".into(),
            edit: Edit::AddBar({
                bar.id = "b9".into();
                bar.clone()
            }),
        },
        ClientMsg::Edit {
            seq: 9,
            base: "rev".into(),
            edit: Edit::MoveKnot {
                id: knot.id.clone(),
                bar: knot.bar.clone(),
                at_m: 0.5,
            },
        },
        ClientMsg::Preview {
            seq: 10,
            trial: LearnTrial {
                knot: knot.id,
                length_error_m: 0.1,
                lateral_error_m: -0.02,
                step: 1.0,
            },
        },
    ];
    let frames: Vec<Vec<u8>> = messages.iter().map(|m| wire::encode(m).unwrap()).collect();
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let (mut decoded, mut applied) = (0, 0);
    for i in 0..CASES {
        let base = &frames[i % frames.len()];
        let mut frame = mutate(base, &mut rng);
        // Raw bytes too, not only the alphabet's.
        if let Some(b) = frame.get_mut(rng.below(base.len())) {
            *b = rng.next() as u8;
        }
        if let Ok(msg) = wire::decode::<ClientMsg>(&frame) {
            decoded += 1;
            if let ClientMsg::Edit { edit, .. } = msg
                && edit.apply(&mut design.clone()).is_ok()
            {
                applied += 1;
            }
        }
    }
    assert!(
        decoded > 0 && applied > 0,
        "{decoded} decoded, {applied} applied"
    );
}
