//! `--set key.path=value`: change any setting of a scenario from the command line.
//!
//! The path names fields with dots and list items by number (`regions.0.state.density=2`,
//! `hydro.viscosity.alpha=0.5`). The value is JSON (`0.5`, `[0.0, 1.0]`, `true`, `null` for
//! `None`) or, failing that, a bare word taken as a string (`Regular`, `None` for the switch).
//! Enum variants with fields are addressed by their variant name (`integrator.Rk2.courant=0.2`).

use serde_json::Value;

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
        let value: Value =
            serde_json::from_str(raw).unwrap_or_else(|_| Value::String(raw.to_string()));
        let mut node = &mut *doc;
        let keys: Vec<&str> = path.split('.').collect();
        for (k, key) in keys.iter().enumerate() {
            let here = keys[..=k].join(".");
            node = match node {
                Value::Object(map) => {
                    // An enum variant with fields is {"Variant": {...}}: allow skipping it.
                    if !map.contains_key(*key) && map.len() == 1 {
                        let inner = map.values_mut().next().expect("one entry");
                        match inner {
                            Value::Object(m) if m.contains_key(*key) => {
                                m.get_mut(*key).expect("checked")
                            }
                            _ => return Err(err(format!("no setting `{here}`"))),
                        }
                    } else {
                        map.get_mut(*key)
                            .ok_or_else(|| err(format!("no setting `{here}`")))?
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
        *node = value;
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
    fn unknown_paths_are_refused() {
        let mut doc = json!({"hydro": {"eta": 1.2}});
        let e = apply(&mut doc, &["hydro.etta=1".into()]).unwrap_err();
        assert_eq!(e.message, "no setting `hydro.etta`");
        assert!(apply(&mut doc, &["hydro".into()]).is_err());
    }
}
