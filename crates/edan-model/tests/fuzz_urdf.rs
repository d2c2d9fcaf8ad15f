//! Property test (the fuzz target of the URDF loader, run with a fixed budget): mutated and
//! arbitrary URDF text gives a model or an error, never a panic.

use edan_model::Model;
use proptest::prelude::*;

fn urdf() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/edan.urdf")).unwrap()
}

/// Mutations of a valid file: bytes replaced, a slice cut out or repeated, numbers made hostile.
#[derive(Clone, Debug)]
enum Mutation {
    Replace(usize, u8),
    Cut(usize, usize),
    Repeat(usize, usize),
    Number(usize, &'static str),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        (any::<usize>(), 0usize..400).prop_map(|(i, n)| Mutation::Cut(i, n)),
        (any::<usize>(), 0usize..400).prop_map(|(i, n)| Mutation::Repeat(i, n)),
        (any::<usize>(), prop::sample::select(vec!["nan", "inf", "-1", "1e308", "-1e308", "0", "", "x", "1 2", "1e-320"]))
            .prop_map(|(i, s)| Mutation::Number(i, s)),
    ]
}

fn apply(text: &str, ms: &[Mutation]) -> String {
    let mut b = text.as_bytes().to_vec();
    for m in ms {
        let n = b.len().max(1);
        match *m {
            Mutation::Replace(i, x) => {
                let i = i % n;
                if i < b.len() {
                    b[i] = x;
                }
            }
            Mutation::Cut(i, k) => {
                let i = i % n;
                let j = (i + k).min(b.len());
                b.drain(i.min(j)..j);
            }
            Mutation::Repeat(i, k) => {
                let i = i % n;
                let j = (i + k).min(b.len());
                let s: Vec<u8> = b[i.min(j)..j].to_vec();
                b.splice(j..j, s);
            }
            Mutation::Number(i, s) => {
                // Replace the number starting at the first digit at or after i.
                let i = i % n;
                if let Some(p) = b[i.min(b.len())..].iter().position(|c| c.is_ascii_digit()) {
                    let st = i + p;
                    let en = st + b[st..].iter().position(|c| !(c.is_ascii_digit() || *c == b'.' || *c == b'e' || *c == b'-')).unwrap_or(0);
                    b.splice(st..en, s.bytes());
                }
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// The fuzz budget: `n` cases in the test suite, times `EDAN_FUZZ_SCALE` for a longer campaign
/// (RELIABILITY.md).
fn budget(n: u32) -> u32 {
    let scale: u32 = std::env::var("EDAN_FUZZ_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    n.saturating_mul(scale.max(1))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: budget(3000), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdf_never_panics(ms in prop::collection::vec(mutation(), 1..6)) {
        let text = apply(&urdf(), &ms);
        let _ = Model::from_urdf_str(&text);
    }

    #[test]
    fn arbitrary_text_never_panics(s in ".{0,400}") {
        prop_assert!(Model::from_urdf_str(&s).is_err());
    }
}

#[test]
fn deeply_nested_xml_is_an_error_not_a_stack_overflow() {
    let deep = format!("<robot name=\"r\">{}{}</robot>", "<link name=\"a\">".repeat(50_000), "</link>".repeat(50_000));
    assert!(Model::from_urdf_str(&deep).is_err());
}
