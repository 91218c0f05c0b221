// Holds web/study.js to the shared table (study_cases.json) that tests/client/study_text_test.cpp
// holds the GLFW client's client/study_text.cpp to.
//
//   const { passed, failures } = runStudyCases(await import('/study.js'), table);

export function runStudyCases(study, table) {
  const failures = [];
  let passed = 0;
  const check = (what, got, want) => {
    if (got === want) {
      passed += 1;
    } else {
      failures.push(`${what}: ${JSON.stringify(got)}, the table lists ${JSON.stringify(want)}`);
    }
  };
  for (const [pn, want] of table.person_names) check(`name ${pn}`, study.dicomPersonName(pn), want);
  for (const [da, want] of table.dates) check(`date ${da}`, study.dicomDate(da), want);
  for (const c of table.patient_cases) check(c.name, study.patientLine(c.welcome), c.line);
  for (const c of table.label_cases) check(c.name, study.labelLine(c.state, c.user), c.line);
  return { passed, failures };
}
