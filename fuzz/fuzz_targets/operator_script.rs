//! The operator's scripts (`groundstation::script::parse_script`, `--script` and a
//! scenario's `mission.script`): any text is a list of steps or an error naming a step and
//! its line; the steps written back (`Display`, one a line) parse to the same steps.

#![no_main]

use groundstation::script::parse_script;
use libfuzzer_sys::fuzz_target;

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(|| {
            [
                "arm; take_off 1.0; wait hover; start; wait 20s; stop; wait disarmed",
                "ARM\ntakeoff 2.5 # climb\nwait nav frontal; wait 500 ms\nkill",
                "wait nav dead_end; wait 1.5s; wait landing;;",
            ]
            .map(|s| s.as_bytes().to_vec())
            .to_vec()
        });
    },
    |data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        let Ok(steps) = parse_script(text) else {
            return;
        };
        let written: Vec<String> = steps.iter().map(ToString::to_string).collect();
        let written = written.join("\n");
        match parse_script(&written) {
            Ok(again) => assert_eq!(again, steps, "{written}"),
            Err(e) => panic!("the steps written back do not parse: {e}\n{written}"),
        }
    }
);
