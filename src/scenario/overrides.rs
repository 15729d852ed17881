//! `--set key.path=value`: change any setting of a scenario from the command line.
//!
//! The path names fields with dots and list items by number (`regions.0.state.density=2`,
//! `hydro.viscosity.alpha=0.5`). The value is RON, as in the scenario file
//! (`gravity.opening=Relative(alpha: 0.0025)`, `gravity=Some((constant: 1.0))`, `None`,
//! `Regular`: [`super::ron_value`]), or JSON (`{"Relative": {"alpha": 0.0025}}`, `null`).
//! Enum variants with fields are addressed by their variant name (`integrator.Rk2.courant=0.2`)
//! or skipped (`integrator.courant=0.2`). A path through an absent section (`None`) switches it
//! on: `gravity.constant=2` on a scenario without gravity gives gravity with `G = 2` and the
//! section's defaults for everything else.

use serde_json::{Map, Value};

/// The value of one `--set`: JSON if it reads as JSON, else RON.
fn value_of(raw: &str) -> Result<Value, String> {
    serde_json::from_str(raw).or_else(|_| super::ron_value::parse(raw))
}

/// The error of one `--set` argument.
#[derive(Debug, Clone, PartialEq)]
pub struct OverrideError {
    pub arg: String,
    pub message: String,
}

/// Apply `key=value` assignments to a JSON view of a scenario.
pub fn apply(doc: &mut Value, sets: &[String]) -> Result<(), OverrideError> {
    for arg in sets {
        let err = |message: String| OverrideError {
            arg: arg.clone(),
            message,
        };
        let (path, raw) = arg
            .split_once('=')
            .ok_or_else(|| err("expected key.path=value".into()))?;
        let value = value_of(raw).map_err(|e| err(format!("`{raw}`: {e}")))?;
        let mut node = &mut *doc;
        let keys: Vec<&str> = path.split('.').collect();
        for (k, key) in keys.iter().enumerate() {
            let here = keys[..=k].join(".");
            if node.is_null() {
                // An absent section: made present, its other settings take their defaults.
                *node = Value::Object(Map::new());
            }
            node = match node {
                Value::Object(map) => {
                    let variant_field = !map.contains_key(*key)
                        && map.len() == 1
                        && map
                            .values()
                            .next()
                            .is_some_and(|inner| inner.get(*key).is_some());
                    if variant_field {
                        // An enum variant with fields is {"Variant": {...}}: allow skipping it.
                        let inner = map.values_mut().next().expect("one entry");
                        inner.get_mut(*key).expect("checked")
                    } else {
                        // A setting left at its default may be absent from the view; an unknown
                        // name is refused when the scenario is read back.
                        map.entry(key.to_string()).or_insert(Value::Null)
                    }
                }
                Value::Array(items) => {
                    let i: usize = key
                        .parse()
                        .map_err(|_| err(format!("`{here}`: expected a list index")))?;
                    let len = items.len();
                    items
                        .get_mut(i)
                        .ok_or_else(|| err(format!("`{here}`: index {i} out of {len}")))?
                }
                _ => return Err(err(format!("`{here}` is not a group of settings"))),
            };
        }
        // `None` where a unit enum variant stands (`switch=None`) is that variant.
        *node = if value.is_null() && node.is_string() {
            Value::String(raw.trim().to_string())
        } else {
            value
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn sets_nested_values_and_list_items() {
        let mut doc = json!({"hydro": {"eta": 1.2}, "regions": [{"spacing": 0.1}],
                             "integrator": {"Rk2": {"courant": 0.3}}});
        apply(
            &mut doc,
            &[
                "hydro.eta=1.5".into(),
                "regions.0.spacing=0.05".into(),
                "integrator.courant=0.2".into(),
            ],
        )
        .unwrap();
        assert_eq!(doc["hydro"]["eta"], json!(1.5));
        assert_eq!(doc["regions"][0]["spacing"], json!(0.05));
        assert_eq!(doc["integrator"]["Rk2"]["courant"], json!(0.2));
    }

    #[test]
    fn ron_values_and_absent_sections() {
        let mut doc = json!({"gravity": null, "hydro": {"eta": 1.2},
                             "outputs": {"every": 0.1}});
        apply(
            &mut doc,
            &[
                "gravity.opening=Relative(alpha: 0.0025)".into(),
                "outputs.every=None".into(),
                "hydro.eta=Some(1.3)".into(),
            ],
        )
        .unwrap();
        assert_eq!(
            doc["gravity"],
            json!({"opening": {"Relative": {"alpha": 0.0025}}})
        );
        assert_eq!(doc["outputs"]["every"], json!(null));
        assert_eq!(doc["hydro"]["eta"], json!(1.3));
        let mut switch = json!({"switch": "Balsara"});
        apply(&mut switch, &["switch=None".into()]).unwrap();
        assert_eq!(switch["switch"], json!("None"));
        let e = apply(&mut doc, &["hydro.eta=(1.0".into()]).unwrap_err();
        assert!(e.message.starts_with("`(1.0`: "), "{}", e.message);
    }

    #[test]
    fn absent_settings_are_added_and_non_paths_refused() {
        let mut doc = json!({"regions": [{"shape": {"Box": {}}}]});
        apply(&mut doc, &["regions.0.superpose=true".into()]).unwrap();
        assert_eq!(doc["regions"][0]["superpose"], json!(true));
        assert!(apply(&mut doc, &["regions".into()]).is_err());
        assert!(apply(&mut doc, &["regions.x=1".into()]).is_err());
        assert!(apply(&mut doc, &["regions.0.superpose.a=1".into()]).is_err());
    }
}
