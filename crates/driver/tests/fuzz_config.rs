//! Fuzzing of the config parser ([`RunConfig::from_toml_str`]): arbitrary bytes, TOML of
//! random shape, and single-field mutations of valid configs.
//!
//! What it proves: whatever the text, the parser returns a config that passes its own
//! validation or a typed [`DriverError`] — never a panic; an error names the key involved
//! (and, where there is one, the value); a field's value is accepted exactly when it lies
//! in the range its doc comment states (the table [`FIELDS`] restates them as the oracle);
//! a valid config round-trips through its TOML unchanged.
//!
//! Case counts are sized so the file runs in a few seconds in release mode;
//! `POREDEM_FUZZ_CASES=<n>` runs `n` cases per property instead.

mod common;

use common::fuzz_config;
use poredem::DriverError;
use poredem::config::RunConfig;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use toml::{Table, Value};

/// The allowed values of one config field, as its doc comment states them.
#[derive(Clone, Copy, Debug)]
enum Kind {
    /// A float in `lo..hi`, each end open or closed; `zero_means_default`: 0 is also
    /// allowed (it selects a derived value).
    Float {
        lo: f64,
        hi: f64,
        lo_open: bool,
        hi_open: bool,
        zero_means_default: bool,
    },
    /// A whole number in `[lo, hi]` of a Rust type whose largest value is `max`.
    Count {
        lo: i64,
        hi: i64,
        max: u64,
    },
    /// One of these words.
    Choice(&'static [&'static str]),
    Bool,
    Path,
}

impl Kind {
    fn accepts_float(self, x: f64) -> bool {
        match self {
            Kind::Float {
                lo,
                hi,
                lo_open,
                hi_open,
                zero_means_default,
            } => {
                (zero_means_default && x == 0.0)
                    || (x.is_finite()
                        && if lo_open { x > lo } else { x >= lo }
                        && if hi_open { x < hi } else { x <= hi })
            }
            _ => false,
        }
    }
}

const fn float(lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> Kind {
    Kind::Float {
        lo,
        hi,
        lo_open,
        hi_open,
        zero_means_default: false,
    }
}
const fn open_closed(lo: f64, hi: f64) -> Kind {
    float(lo, hi, true, false)
}
const fn closed(lo: f64, hi: f64) -> Kind {
    float(lo, hi, false, false)
}
const U32: u64 = u32::MAX as u64;
const U64: u64 = u64::MAX;

/// Every field of a config: (table, key, allowed values). "" is the top level.
const FIELDS: &[(&str, &str, Kind)] = &[
    (
        "",
        "experiment",
        Kind::Choice(&["undrained", "constant-volume", "drained", "prepare"]),
    ),
    (
        "",
        "seed",
        Kind::Count {
            lo: 0,
            hi: i64::MAX,
            max: U64,
        },
    ),
    (
        "sample",
        "particles",
        Kind::Count {
            lo: 50,
            hi: 200_000,
            max: U64,
        },
    ),
    ("sample", "d50", open_closed(0.0, 1.0)),
    ("sample", "uniformity", closed(1.0, 3.0)),
    ("sample", "aspect_ratio", closed(1.0, 3.0)),
    (
        "sample",
        "preparation",
        Kind::Choice(&["moist-tamped", "pluviated", "compacted"]),
    ),
    (
        "sample",
        "floater_removal",
        Kind::Choice(&["all", "two-per-pore", "one-per-pore", "none"]),
    ),
    (
        "sample",
        "tamping_cycles",
        Kind::Count {
            lo: 1,
            hi: 50,
            max: U32,
        },
    ),
    (
        "sample",
        "tamping_recompaction",
        Kind::Choice(&["servo", "alternating"]),
    ),
    ("sample", "tamping_phase_crossings", open_closed(0.0, 1e4)),
    ("sample", "confining_stress", open_closed(0.0, 1e9)),
    (
        "sample",
        "thickness",
        Kind::Float {
            lo: 0.0,
            hi: 1.0,
            lo_open: true,
            hi_open: false,
            zero_means_default: true,
        },
    ),
    ("material", "young_modulus", open_closed(0.0, 1e12)),
    (
        "material",
        "stiffness_number",
        Kind::Float {
            lo: 10.0,
            hi: 1e7,
            lo_open: false,
            hi_open: false,
            zero_means_default: true,
        },
    ),
    ("material", "stiffness_ratio", open_closed(0.0, 1.0)),
    ("material", "friction", closed(0.0, 10.0)),
    ("material", "density", open_closed(0.0, 1e5)),
    ("material", "contact_damping", closed(0.0, 1e-3)),
    ("material", "global_damping", closed(0.0, 1e9)),
    ("material", "rotational_damping_factor", closed(0.0, 100.0)),
    (
        "material",
        "time_step_fraction",
        float(0.0, 1.0, true, true),
    ),
    ("fluid", "bulk_modulus", open_closed(0.0, 1e11)),
    ("fluid", "viscosity", open_closed(0.0, 1e3)),
    ("fluid", "conduit_diameter", open_closed(0.0, 1e-2)),
    (
        "fluid",
        "conduit_law",
        Kind::Choice(&["hagen-poiseuille", "slit"]),
    ),
    ("fluid", "drainage", Kind::Choice(&["none", "top-bottom"])),
    ("loading", "axial_strain", open_closed(0.0, 0.5)),
    ("loading", "physical_strain_rate", open_closed(0.0, 1e3)),
    ("loading", "inertial_number", open_closed(0.0, 0.1)),
    (
        "loading",
        "servo_gain",
        Kind::Float {
            lo: 0.0,
            hi: 1e6,
            lo_open: true,
            hi_open: false,
            zero_means_default: true,
        },
    ),
    ("loading", "lateral_start_rate", closed(0.0, 1.0)),
    ("loading", "ramp_crossings", closed(0.0, 100.0)),
    ("output", "directory", Kind::Path),
    (
        "output",
        "rows_per_percent",
        Kind::Count {
            lo: 1,
            hi: 10_000,
            max: U32,
        },
    ),
    (
        "output",
        "snapshots",
        Kind::Count {
            lo: 0,
            hi: 1000,
            max: U32,
        },
    ),
    (
        "output",
        "checkpoint_every_rows",
        Kind::Count {
            lo: 1,
            hi: 1_000_000,
            max: U32,
        },
    ),
    ("output", "plots", Kind::Bool),
    ("output", "progress", Kind::Bool),
    (
        "numerics",
        "threads",
        Kind::Count {
            lo: 0,
            hi: 1024,
            max: U64,
        },
    ),
    (
        "numerics",
        "check_every_steps",
        Kind::Count {
            lo: 1,
            hi: 1_000_000_000,
            max: U64,
        },
    ),
    ("numerics", "max_overlap_ratio", open_closed(0.0, 1.0)),
    (
        "numerics",
        "flow_interval",
        Kind::Count {
            lo: 1,
            hi: 1_000_000,
            max: U32,
        },
    ),
];

fn full_key(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    }
}

/// A valid value of a field: the ends of its range (or just inside an open end), or a
/// value spread over the range on a log or linear scale.
fn valid_value(kind: Kind) -> BoxedStrategy<Value> {
    match kind {
        Kind::Float {
            lo,
            hi,
            lo_open,
            hi_open,
            zero_means_default,
        } => {
            let low = if lo_open { lo.next_up() } else { lo };
            let high = if hi_open { hi.next_down() } else { hi };
            let mut options = vec![Just(low).boxed(), Just(high).boxed()];
            options.push(
                (0.0f64..=1.0)
                    .prop_map(move |t| low + t * (high - low))
                    .boxed(),
            );
            if low > 0.0 {
                let (a, b) = (low.ln(), high.ln());
                options.push(
                    (0.0f64..=1.0)
                        .prop_map(move |t| (a + t * (b - a)).exp().clamp(low, high))
                        .boxed(),
                );
            }
            if zero_means_default {
                options.push(Just(0.0).boxed());
            }
            proptest::strategy::Union::new(options)
                .prop_map(Value::Float)
                .boxed()
        }
        Kind::Count { lo, hi, .. } => prop_oneof![Just(lo), Just(hi), lo..=hi]
            .prop_map(Value::Integer)
            .boxed(),
        Kind::Choice(words) => proptest::sample::select(words)
            .prop_map(|w| Value::String(w.to_string()))
            .boxed(),
        Kind::Bool => any::<bool>().prop_map(Value::Boolean).boxed(),
        Kind::Path => "[a-zA-Z0-9_./ éø-]{0,24}".prop_map(Value::String).boxed(),
    }
}

/// A valid config as a TOML table, with every field (or, with `sparse`, a random subset)
/// set to a random valid value.
fn valid_table() -> impl Strategy<Value = Table> {
    let values: Vec<_> = FIELDS
        .iter()
        .map(|&(_, _, kind)| (valid_value(kind), any::<bool>()))
        .collect();
    (values, any::<bool>()).prop_map(|(values, sparse)| {
        let mut root = Table::new();
        for ((table, key, _), (value, keep)) in FIELDS.iter().zip(values) {
            if sparse && !keep && *key != "experiment" {
                continue;
            }
            if *key == "from" && value.as_str() == Some("") {
                continue; // an empty `from` path means nothing; leave it unset
            }
            let target = if table.is_empty() {
                &mut root
            } else {
                root.entry(table.to_string())
                    .or_insert_with(|| Value::Table(Table::new()))
                    .as_table_mut()
                    .unwrap()
            };
            target.insert(key.to_string(), value);
        }
        root
    })
}

fn set(root: &mut Table, table: &str, key: &str, value: Option<Value>) {
    let target = if table.is_empty() {
        root
    } else {
        root.entry(table.to_string())
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .unwrap()
    };
    match value {
        Some(v) => {
            target.insert(key.to_string(), v);
        }
        None => {
            target.remove(key);
        }
    }
}

fn get<'a>(root: &'a Table, table: &str, key: &str) -> Option<&'a Value> {
    if table.is_empty() {
        root.get(key)
    } else {
        root.get(table)?.as_table()?.get(key)
    }
}

/// Parse the way the program does; `Ok` configs must pass their own validation.
fn parse(text: &str) -> Result<RunConfig, DriverError> {
    let result = RunConfig::from_toml_str(text, "fuzz.toml");
    if let Ok(c) = &result {
        assert!(
            c.validate("fuzz.toml").is_ok(),
            "returned config is invalid"
        );
    }
    result
}

/// Every error names the file; the message is one the user can act on.
fn check_error_shape(e: &DriverError) -> Result<(), TestCaseError> {
    let message = e.to_string();
    prop_assert!(message.starts_with("fuzz.toml"), "{message}");
    prop_assert!(
        matches!(
            e,
            DriverError::ConfigSyntax { .. }
                | DriverError::UnknownKey { .. }
                | DriverError::InvalidConfig { .. }
        ),
        "unexpected variant: {e:?}"
    );
    Ok(())
}

/// The value as an error message quotes it.
fn shown(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A value the error message can be expected to quote verbatim (a number, a boolean, a
/// word without characters TOML or the message would escape).
fn plain_scalar(value: &Value) -> bool {
    match value {
        Value::Integer(_) | Value::Boolean(_) => true,
        Value::String(s) => !s.is_empty() && s.chars().all(|c| c.is_alphanumeric() || c == '_'),
        _ => false,
    }
}

/// A mutation of one field.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the value (any type, any value).
    Replace(Value),
    /// Remove the key.
    Remove,
    /// Rename the key to one the schema does not have.
    Rename(String),
}

fn any_value() -> impl Strategy<Value = Value> {
    let special = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-0.0),
        Just(0.0),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(f64::MAX),
        Just(-1.0),
        Just(1e300),
    ];
    let leaf = prop_oneof![
        4 => special.prop_map(Value::Float),
        4 => any::<f64>().prop_map(Value::Float),
        2 => (-1e6f64..1e6).prop_map(Value::Float),
        4 => any::<i64>().prop_map(Value::Integer),
        4 => (-100i64..2_000_000).prop_map(Value::Integer),
        2 => "\\PC{0,12}".prop_map(Value::String),
        1 => any::<bool>().prop_map(Value::Boolean),
    ];
    leaf.prop_recursive(2, 6, 3, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..3).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..3)
                .prop_map(|m| Value::Table(m.into_iter().collect())),
        ]
    })
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        8 => any_value().prop_map(Mutation::Replace),
        1 => Just(Mutation::Remove),
        2 => "[a-z_]{1,20}".prop_map(Mutation::Rename),
    ]
}

/// Whether the config accepts `value` for a field of this kind (the oracle).
fn accepted(kind: Kind, value: &Value) -> bool {
    match (kind, value) {
        (Kind::Float { .. }, Value::Float(x)) => kind.accepts_float(*x),
        // An integer is read as a float where a float is expected.
        (Kind::Float { .. }, Value::Integer(i)) => kind.accepts_float(*i as f64),
        (Kind::Count { lo, hi, max }, Value::Integer(i)) => {
            *i >= lo && *i <= hi && (*i as u64) <= max
        }
        (Kind::Choice(words), Value::String(s)) => words.contains(&s.as_str()),
        (Kind::Bool, Value::Boolean(_)) => true,
        (Kind::Path, Value::String(_)) => true,
        _ => false,
    }
}

proptest! {
    #![proptest_config(fuzz_config(3000))]

    /// Arbitrary bytes (as the lossy UTF-8 a file read would give) never panic the
    /// parser.
    #[test]
    fn arbitrary_bytes_give_a_config_or_a_typed_error(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = parse(&text) {
            check_error_shape(&e)?;
        }
    }

    /// Text made of TOML's own punctuation and the schema's words (far likelier than
    /// random bytes to get deep into the parser and the schema) never panics it.
    #[test]
    fn toml_like_text_gives_a_config_or_a_typed_error(
        parts in prop::collection::vec(prop_oneof![
            Just("[".to_string()), Just("]".to_string()), Just("=".to_string()),
            Just("\n".to_string()), Just("\"".to_string()), Just(".".to_string()),
            Just("{".to_string()), Just("}".to_string()), Just(",".to_string()),
            Just(" ".to_string()), Just("#".to_string()), Just("'''".to_string()),
            Just("nan".to_string()), Just("-inf".to_string()), Just("1e999".to_string()),
            Just("é".to_string()), Just("\u{1F600}".to_string()), Just("\r\n".to_string()),
            proptest::sample::select(FIELDS).prop_map(|f| f.0.to_string()),
            proptest::sample::select(FIELDS).prop_map(|f| f.1.to_string()),
            proptest::sample::select(FIELDS).prop_map(|f| format!("{} = ", f.1)),
            any::<i64>().prop_map(|i| i.to_string()),
            any::<f64>().prop_map(|x| format!("{x:e}")),
            "[a-z_]{1,10}",
        ], 0..60),
    ) {
        let text: String = parts.concat();
        if let Err(e) = parse(&text) {
            check_error_shape(&e)?;
        }
    }

    /// A valid config (every field at a random valid value, or a random subset set and
    /// the rest defaulted) parses, and its TOML parses back to an equal config that
    /// writes the same TOML.
    #[test]
    fn a_valid_config_parses_and_round_trips_through_its_toml(table in valid_table()) {
        let text = toml::to_string(&table).unwrap();
        let config = parse(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        // Every field set in the text has that value in the config.
        let written: Table = toml::from_str(&config.to_toml()).unwrap();
        for &(t, key, _) in FIELDS {
            if let Some(v) = get(&table, t, key) {
                prop_assert_eq!(Some(v), get(&written, t, key), "{}", full_key(t, key));
            }
        }
        let again = parse(&config.to_toml()).unwrap();
        prop_assert_eq!(&again, &config);
        prop_assert_eq!(again.to_toml(), config.to_toml());
    }

    /// One field of a valid config replaced by any value of any type, removed, or
    /// renamed: the config is accepted exactly when the oracle accepts the value, and a
    /// refusal names the key (and the value).
    #[test]
    fn a_mutated_field_is_accepted_iff_in_range_and_refusals_name_the_key(
        table in valid_table(),
        field in 0..FIELDS.len(),
        mutation in mutation(),
    ) {
        let (t, key, kind) = FIELDS[field];
        let mut table = table;
        let name = full_key(t, key);
        match &mutation {
            Mutation::Replace(value) => set(&mut table, t, key, Some(value.clone())),
            Mutation::Remove => set(&mut table, t, key, None),
            Mutation::Rename(new_key) => {
                if FIELDS.iter().any(|f| f.0 == t && f.1 == new_key)
                    || FIELDS.iter().any(|f| f.0.is_empty() && f.1 == new_key)
                    || ["sample", "material", "fluid", "loading", "output", "numerics"]
                        .contains(&new_key.as_str())
                {
                    return Ok(()); // renamed onto a real key: another case
                }
                let old = get(&table, t, key).cloned().unwrap_or(Value::Boolean(true));
                set(&mut table, t, key, None);
                set(&mut table, t, new_key, Some(old));
            }
        }
        let text = toml::to_string(&table).unwrap();
        let result = parse(&text);
        match (&mutation, result) {
            (Mutation::Remove, Ok(config)) => {
                // A missing key takes its default.
                prop_assert!(key != "experiment");
                let written: Table = toml::from_str(&config.to_toml()).unwrap();
                let default = RunConfig::default_for(config.experiment);
                let defaults: Table = toml::from_str(&default.to_toml()).unwrap();
                prop_assert_eq!(get(&written, t, key), get(&defaults, t, key), "{}", name);
            }
            (Mutation::Remove, Err(e)) => {
                prop_assert_eq!(key, "experiment", "{}", e);
                prop_assert!(e.to_string().contains("missing field `experiment`"), "{}", e);
            }
            (Mutation::Rename(new_key), result) => {
                let e = result.expect_err("an unknown key is refused");
                check_error_shape(&e)?;
                // The unknown key is named, unless the missing `experiment` is found first.
                let message = e.to_string();
                let unknown = full_key(t, new_key);
                prop_assert!(
                    message.contains(&format!("unknown key `{unknown}`"))
                        || (key == "experiment" && message.contains("missing field `experiment`")),
                    "{}", message
                );
            }
            (Mutation::Replace(value), result) => {
                let ok = accepted(kind, value);
                match result {
                    Ok(config) => {
                        prop_assert!(ok, "{name} = {value} was accepted: {config:?}");
                    }
                    Err(e) => {
                        prop_assert!(!ok, "{name} = {value} was refused: {e}");
                        check_error_shape(&e)?;
                        let message = e.to_string();
                        // The key is named: in a range error, a type error, a bad enum word
                        // or (for a table given where a value belongs) the unknown key.
                        // (A table given for a value is named by its `[header]`.)
                        let names_key = message.contains(&format!("`{name}`"))
                            || message.contains(&format!("`{name}."))
                            || message.contains(&format!("[{name}]"))
                            || message.contains(&format!("[{name}."));
                        prop_assert!(names_key, "{name} = {value}: {message}");
                        if let DriverError::InvalidConfig { problems, .. } = &e {
                            prop_assert_eq!(problems.len(), 1, "{:?}", problems);
                            let expected = match value {
                                // Integers are checked as the f64 they are read into.
                                Value::Integer(i) => format!("`{name}` = {}", *i as f64),
                                Value::Float(x) => format!("`{name}` = {x}"),
                                _ => unreachable!("only numbers reach validation"),
                            };
                            prop_assert!(problems[0].contains(&expected), "{:?}", problems);
                            prop_assert!(problems[0].contains("allowed range"), "{:?}", problems);
                        } else if plain_scalar(value) {
                            // Type errors and unknown words quote the value.
                            let text_value = shown(value);
                            prop_assert!(message.contains(&text_value), "{name} = {value}: {message}");
                        }
                    }
                }
            }
        }
    }
}
