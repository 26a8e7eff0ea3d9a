//! The design document: examples parse, round-trip, and every kind of bad input is refused with
//! the JSON path and reason of each problem; arbitrary input never panics.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::Design;
use proptest::prelude::*;
use serde_json::{Value, json};

const DESIGNS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../designs");

fn munter() -> Value {
    let text = std::fs::read_to_string(format!("{DESIGNS}/munter-hitch-experiment.json"))
        .expect("example design");
    serde_json::from_str(&text).expect("example is JSON")
}

/// The problems of a design as `path: reason` lines.
fn problems(v: &Value) -> Vec<String> {
    match Design::from_json(&v.to_string()) {
        Ok(_) => Vec::new(),
        Err(e) => {
            e.0.iter()
                .map(|e| format!("{}: {}", e.path, e.reason))
                .collect()
        }
    }
}

fn has(problems: &[String], path: &str, words: &str) -> bool {
    problems
        .iter()
        .any(|p| p.starts_with(&format!("{path}: ")) && p.contains(words))
}

#[test]
fn every_example_design_is_valid_and_round_trips() {
    let mut count = 0;
    for entry in std::fs::read_dir(DESIGNS).expect("designs folder") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read_to_string(&path).expect("readable");
            let design =
                Design::from_json(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let again =
                Design::from_json(&design.to_json_pretty()).expect("the printed design parses");
            assert_eq!(design, again, "{}", path.display());
            count += 1;
        }
    }
    assert!(
        count >= 4,
        "the munter experiment, canopy, footbridge and the infeasible demo"
    );
}

#[test]
fn the_schema_describes_the_document() {
    let schema = Design::json_schema();
    let props = &schema["properties"];
    for field in [
        "format", "name", "rope", "vehicles", "bars", "knots", "ropes",
    ] {
        assert!(props.get(field).is_some(), "schema lacks {field}");
    }
    assert_eq!(
        schema["additionalProperties"],
        json!(false),
        "unknown fields are refused"
    );
}

#[test]
fn unknown_references_are_named_by_path() {
    let mut d = munter();
    d["knots"][1]["bar"] = json!("b9");
    d["ropes"][0]["vehicle"] = json!("q7");
    d["ropes"][0]["links"][0]["to"] = json!("nowhere");
    let p = problems(&d);
    assert!(has(&p, "knots[1].bar", "unknown bar \"b9\""), "{p:?}");
    assert!(has(&p, "ropes[0].vehicle", "unknown vehicle"), "{p:?}");
    assert!(has(&p, "ropes[0].links[0].to", "unknown knot"), "{p:?}");
    assert_eq!(p.len(), 3, "one line per problem: {p:?}");
}

#[test]
fn geometry_problems_are_named_by_path() {
    let mut d = munter();
    d["bars"][0]["to"] = d["bars"][0]["from"].clone();
    d["knots"][1]["at_m"] = json!(5.0);
    d["ropes"][0]["links"][0]["length_m"] = json!(-1.0);
    d["bars"][1]["radius_m"] = json!(0.0);
    let p = problems(&d);
    assert!(has(&p, "bars[0].to", "zero length"), "{p:?}");
    assert!(has(&p, "knots[1].at_m", "beyond the end of bar"), "{p:?}");
    assert!(
        has(&p, "ropes[0].links[0].length_m", "must be positive"),
        "{p:?}"
    );
    assert!(has(&p, "bars[1].radius_m", "must be positive"), "{p:?}");
}

#[test]
fn duplicate_ids_and_bad_pdata_are_named_by_path() {
    let mut d = munter();
    d["knots"][1]["id"] = json!("k0");
    let p = problems(&d);
    assert!(has(&p, "knots[1].id", "duplicate knot id \"k0\""), "{p:?}");

    let mut d = munter();
    d["knots"][1]["type"] = json!("custom");
    d["knots"][1]["pdata"] = json!([[1, 2], [2, 2], [1, -1]]);
    let p = problems(&d);
    assert!(p.iter().all(|l| l.starts_with("knots[1].pdata: ")), "{p:?}");
    assert!(!p.is_empty());

    let mut d = munter();
    d["knots"][1]["type"] = json!("bowline");
    assert!(has(
        &problems(&d),
        "knots[1].type",
        "unknown knot type \"bowline\""
    ));
}

#[test]
fn non_finite_and_malformed_numbers_are_refused() {
    let text = munter()
        .to_string()
        .replace("\"weight_per_m\":0.012", "\"weight_per_m\":1e999");
    let err = Design::from_json(&text).expect_err("infinite weight");
    assert_eq!(err.0.len(), 1);
    assert_eq!(err.0[0].path, "rope.weight_per_m");

    let mut d = munter();
    d["vehicles"][0]["home"] = json!([0.0, "up", 0.0]);
    let p = problems(&d);
    assert!(
        p.len() == 1 && p[0].starts_with("vehicles[0].home[1]: "),
        "{p:?}"
    );

    for token in ["NaN", "Infinity", "-Infinity"] {
        let text = munter().to_string().replace(
            "\"at_m\":1.0,\"bar\":\"b1\"",
            &format!("\"at_m\":{token},\"bar\":\"b1\""),
        );
        let err = Design::from_json(&text).expect_err("not a JSON number");
        assert_eq!(err.0[0].path, "knots[1].at_m", "{token}");
        assert!(err.0[0].reason.contains("finite number"), "{token}: {err}");
    }

    let err = Design::from_json("{\"format\": \"flyknot/1\",").expect_err("truncated");
    assert!(err.0[0].reason.contains("malformed JSON"), "{err}");
}

#[test]
fn unknown_fields_are_errors_not_dropped() {
    let mut d = munter();
    d["knots"][1]["colour"] = json!("red");
    let p = problems(&d);
    assert!(
        p.len() == 1 && p[0].starts_with("knots[1]") && p[0].contains("colour"),
        "{p:?}"
    );
}

#[test]
fn ropes_start_at_anchors_and_knots_are_tied_once() {
    let mut d = munter();
    d["ropes"][0]["start"] = json!("k1");
    let p = problems(&d);
    assert!(has(&p, "ropes[0].start", "starts at an anchor"), "{p:?}");

    let mut d = munter();
    let link = d["ropes"][0]["links"][0].clone();
    d["ropes"][0]["links"]
        .as_array_mut()
        .expect("links")
        .push(link);
    let p = problems(&d);
    assert!(
        has(
            &p,
            "ropes[0].links[1].to",
            "already used at ropes[0].links[0].to"
        ),
        "{p:?}"
    );
}

/// A random JSON value: numbers (huge, tiny, negative), strings, booleans, nulls, arrays.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>()
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        any::<i64>().prop_map(|x| json!(x)),
        "[a-z0-9-]{0,8}".prop_map(Value::String),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop::collection::vec(inner, 0..4).prop_map(Value::Array)
    })
}

/// Every leaf path of a JSON value, as pointer strings.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m
            .iter()
            .for_each(|(k, x)| pointers(x, format!("{at}/{k}"), out)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| pointers(x, format!("{at}/{i}"), out)),
        _ => {}
    }
    out.push(at);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn mutated_designs_never_panic_and_every_rejection_says_why(pick in any::<prop::sample::Index>(), value in any_json(), delete in any::<bool>()) {
        let mut d = munter();
        let mut all = Vec::new();
        pointers(&d, String::new(), &mut all);
        let target = pick.get(&all).clone();
        if delete {
            if let Some((parent, key)) = target.rsplit_once('/') {
                match d.pointer_mut(parent) {
                    Some(Value::Object(m)) => { m.remove(key); }
                    Some(Value::Array(a)) => {
                        if let Ok(i) = key.parse::<usize>() && i < a.len() {
                            a.remove(i);
                        }
                    }
                    _ => {}
                }
            }
        } else if let Some(slot) = d.pointer_mut(&target) {
            *slot = value;
        }
        if let Err(errs) = Design::from_json(&d.to_string()) {
            prop_assert!(!errs.0.is_empty());
            for e in &errs.0 {
                prop_assert!(!e.reason.trim().is_empty(), "a rejection without a reason");
            }
        } else if let Ok(design) = Design::from_json(&d.to_string()) {
            // Whatever validates must also plan without panicking.
            let _ = flyknot::plan(&design);
        }
    }

    #[test]
    fn arbitrary_text_never_panics(text in ".{0,200}") {
        if let Err(errs) = Design::from_json(&text) {
            prop_assert!(errs.0.iter().all(|e| !e.reason.is_empty()));
        }
    }
}
