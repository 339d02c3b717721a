//! The FMU target's text (issue 18 item 4): per subsystem, an FMI 2.0 co-simulation wrapper in
//! C99 around the C target's controller, and its `modelDescription.xml`. Compiling and zipping
//! them into `NAME.fmu` is the CLI's (`hac::fmu`), which has a compiler and a zip writer; this
//! module only writes text, from the same [`Law`] as every target.
//!
//! The FMU is a sampled-data controller: `fmi2DoStep(t, h)` takes `h / DT` controller samples
//! (`h` must be a whole number of samples; `canHandleVariableCommunicationStepSize` is false),
//! each with the inputs set before the call, held; the outputs `u` after the call are those of
//! the last sample, to be held until the next communication point. A refused sample (NaN or
//! infinite input, a magnitude beyond 1e150, a sensor range, a state that would overflow) makes
//! `fmi2DoStep` return `fmi2Error` with the controller untouched and the refusal's status code in
//! the `status` output.

use std::fmt::Write as _;

use hac_dsl::spec::Subsystem;

use super::c::{self, CFiles};
use crate::law::Law;

/// One subsystem's FMU text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FmuFiles {
    /// `PREFIX_SUB`: the model identifier, the shared library's name.
    pub model_identifier: String,
    /// FMI 2.0 `modelDescription.xml`.
    pub model_description: String,
    /// `fmu_SUB.c`: the fmi2 functions, calling the C target's `PREFIX_SUB_*`.
    pub wrapper: String,
    /// The wrapper's file name.
    pub wrapper_name: String,
    /// The GUID in both (derived from the spec hash and the subsystem's name).
    pub guid: String,
}

/// A spec's FMUs: the C target's files and one wrapper and model description per subsystem.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FmuSources {
    pub c: CFiles,
    pub fmus: Vec<FmuFiles>,
}

/// One input or output variable: its name, description and where it lives.
struct Var {
    name: String,
    description: String,
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// The real inputs in value-reference order: y_p, z_p, y_g, command (the step's arguments).
fn inputs(sub: &Subsystem, law: &Law) -> Vec<Var> {
    let sz = &law.sizes;
    let mut v = Vec::new();
    let named = |group: &str, what: &str, names: &[String], n: usize, v: &mut Vec<Var>| {
        for i in 0..n {
            let signal = names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("{}", i + 1));
            v.push(Var {
                name: format!("{group}.{signal}"),
                description: format!("{what} `{signal}` (deviation from trim, base units)"),
            });
        }
    };
    named("y_p", "inner measured output", &sub.measured, sz.l, &mut v);
    named(
        "z_p",
        "inner regulated output",
        &sub.regulated,
        sz.n_e,
        &mut v,
    );
    named(
        "y_g",
        "outer measured output",
        &sub.outer_measured,
        sz.p_g,
        &mut v,
    );
    for i in 0..sz.nc {
        let closed = sub
            .outer_regulated
            .get(i)
            .filter(|_| law.has_outer && i < sz.n_f)
            .map(|s| format!("z_g,cmd of `{s}` with the outer loop closed"));
        let open = sub
            .regulated
            .get(i)
            .filter(|_| i < sz.n_e)
            .map(|s| format!("z_p,cmd of `{s}` with it open"));
        let what: Vec<String> = closed.into_iter().chain(open).collect();
        v.push(Var {
            name: format!("command.{}", i + 1),
            description: format!("command entry {}: {}", i + 1, what.join(", ")),
        });
    }
    v
}

/// The GUID of a subsystem's FMU: the spec's FNV-1a 64 and the subsystem name's, as 8-4-4-4-12.
fn guid(hash: u64, name: &str) -> String {
    let h2 = hac_runtime::fixed::fnv1a64(name.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        hash >> 32,
        (hash >> 16) & 0xffff,
        hash & 0xffff,
        h2 >> 48,
        h2 & 0xffff_ffff_ffff
    )
}

/// The FMUs of a spec's subsystems (`laws` in the spec's order).
pub(super) fn render(
    c: CFiles,
    subs: &[Subsystem],
    laws: &[Law],
    hash: u64,
    header_comment: &str,
) -> FmuSources {
    let fmus = subs
        .iter()
        .zip(laws)
        .map(|(sub, law)| one(&c.prefix, sub, law, hash, header_comment))
        .collect();
    FmuSources { c, fmus }
}

fn one(prefix: &str, sub: &Subsystem, law: &Law, hash: u64, header_comment: &str) -> FmuFiles {
    let id = format!("{prefix}_{}", law.subsystem);
    let up = id.to_uppercase();
    let guid = guid(hash, &law.subsystem);
    let ins = inputs(sub, law);
    let sz = &law.sizes;
    let nin = ins.len();
    let m = sz.m;

    // modelDescription.xml: reals (inputs, then outputs u), integers (limiter, status),
    // booleans (adaptation, robust, outer_loop); value references per type from 0.
    let mut md = String::new();
    let _ = write!(
        md,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <fmiModelDescription fmiVersion=\"2.0\" modelName=\"{id}\" guid=\"{guid}\"\n\
         \x20 description=\"hac controller of subsystem `{sub_name}`: {dt} s samples, {m} inputs\"\n\
         \x20 generationTool=\"hac-codegen {version}\" variableNamingConvention=\"flat\"\n\
         \x20 numberOfEventIndicators=\"0\">\n\
         \x20 <CoSimulation modelIdentifier=\"{id}\" canHandleVariableCommunicationStepSize=\"false\"\n\
         \x20   canInterpolateInputs=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\"\n\
         \x20   canNotUseMemoryManagementFunctions=\"false\" canGetAndSetFMUstate=\"false\"\n\
         \x20   canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n\
         \x20 <DefaultExperiment startTime=\"0\" stepSize=\"{dt}\"/>\n\
         \x20 <ModelVariables>\n",
        sub_name = xml(&law.subsystem),
        dt = c::c_lit(law.dt),
        version = env!("CARGO_PKG_VERSION"),
    );
    let mut index = 0;
    let mut outputs = Vec::new();
    for (vr, v) in ins.iter().enumerate() {
        index += 1;
        let _ = write!(
            md,
            "    <!-- {index} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" \
             causality=\"input\" variability=\"continuous\"\n      description=\"{}\">\n      \
             <Real start=\"0\"/>\n    </ScalarVariable>\n",
            xml(&v.name),
            xml(&v.description)
        );
    }
    for j in 0..m {
        index += 1;
        outputs.push(index);
        let name = sub
            .inputs
            .get(j)
            .map_or_else(|| format!("{}", j + 1), |s| s.name.clone());
        let _ = write!(
            md,
            "    <!-- {index} -->\n    <ScalarVariable name=\"u.{}\" valueReference=\"{}\" \
             causality=\"output\" variability=\"discrete\" initial=\"calculated\"\n      \
             description=\"control `{}` (deviation from trim), held until the next step\">\n      \
             <Real/>\n    </ScalarVariable>\n",
            xml(&name),
            nin + j,
            xml(&name)
        );
    }
    let limiters: Vec<String> = law
        .limiters
        .iter()
        .enumerate()
        .map(|(i, l)| format!("{i} = `{}`", l.name))
        .collect();
    let limiter_doc = if limiters.is_empty() {
        "selected limiter: -1 (the subsystem has none)".to_string()
    } else {
        format!("selected limiter: -1 none, {}", limiters.join(", "))
    };
    index += 1;
    let _ = write!(
        md,
        "    <!-- {index} -->\n    <ScalarVariable name=\"limiter\" valueReference=\"0\" \
         causality=\"parameter\" variability=\"tunable\"\n      description=\"{}\">\n      \
         <Integer start=\"-1\" min=\"-1\" max=\"{}\"/>\n    </ScalarVariable>\n",
        xml(&limiter_doc),
        law.limiters.len() as i64 - 1
    );
    index += 1;
    outputs.push(index);
    let _ = write!(
        md,
        "    <!-- {index} -->\n    <ScalarVariable name=\"status\" valueReference=\"1\" \
         causality=\"output\" variability=\"discrete\" initial=\"calculated\"\n      \
         description=\"status of the last sample: 0 ok, 1 non-finite input, 2 input beyond \
         1e150, 3 sensor range, 4 state would overflow\">\n      <Integer/>\n    \
         </ScalarVariable>\n"
    );
    for (vr, (name, doc)) in [
        ("adaptation", "Theta integrated (true) or frozen"),
        (
            "robust",
            "the robust additions (hedging, freezing, projection) on",
        ),
        (
            "outer_loop",
            "outer loop closed (no effect without an outer loop)",
        ),
    ]
    .iter()
    .enumerate()
    {
        index += 1;
        let start = if *name == "outer_loop" && !law.has_outer {
            "false"
        } else {
            "true"
        };
        let _ = write!(
            md,
            "    <!-- {index} -->\n    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" \
             causality=\"parameter\" variability=\"tunable\"\n      description=\"{doc}\">\n      \
             <Boolean start=\"{start}\"/>\n    </ScalarVariable>\n"
        );
    }
    md.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for o in &outputs {
        let _ = writeln!(md, "      <Unknown index=\"{o}\"/>");
    }
    md.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for o in &outputs {
        let _ = writeln!(md, "      <Unknown index=\"{o}\"/>");
    }
    md.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");

    let wrapper = wrapper_text(prefix, &id, &up, &guid, nin, m, law, header_comment);
    FmuFiles {
        wrapper_name: format!("fmu_{}.c", law.subsystem),
        model_identifier: id,
        model_description: md,
        wrapper,
        guid,
    }
}

/// The fmi2 functions of one subsystem's FMU. The FMI 2.0 types are declared here with the
/// standard's definitions (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), so that the sources
/// build with only a C99 compiler.
#[allow(clippy::too_many_arguments)]
fn wrapper_text(
    prefix: &str,
    id: &str,
    up: &str,
    guid: &str,
    nin: usize,
    m: usize,
    law: &Law,
    header_comment: &str,
) -> String {
    let sz = &law.sizes;
    let (l, ne, pg) = (sz.l, sz.n_e, sz.p_g);
    let st = prefix.to_uppercase();
    let mut s = String::new();
    let _ = write!(
        s,
        "{header_comment}//\n\
         // FMI 2.0 co-simulation wrapper of subsystem `{sub}` (model identifier {id}).\n\
         #include \"{prefix}.h\"\n\n#include <math.h>\n#include <stddef.h>\n\n\
         typedef void *fmi2Component;\ntypedef void *fmi2ComponentEnvironment;\ntypedef void *fmi2FMUstate;\n\
         typedef unsigned int fmi2ValueReference;\ntypedef double fmi2Real;\ntypedef int fmi2Integer;\n\
         typedef int fmi2Boolean;\ntypedef char fmi2Char;\ntypedef const fmi2Char *fmi2String;\n\
         typedef char fmi2Byte;\n\
         typedef enum {{ fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending }} fmi2Status;\n\
         typedef enum {{ fmi2ModelExchange, fmi2CoSimulation }} fmi2Type;\n\
         typedef enum {{ fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated }} fmi2StatusKind;\n\
         typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);\n\
         typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);\n\
         typedef void (*fmi2CallbackFreeMemory)(void *);\n\
         typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);\n\
         typedef struct {{\n    fmi2CallbackLogger logger;\n    fmi2CallbackAllocateMemory allocateMemory;\n\
         \x20   fmi2CallbackFreeMemory freeMemory;\n    fmi2StepFinished stepFinished;\n\
         \x20   fmi2ComponentEnvironment componentEnvironment;\n}} fmi2CallbackFunctions;\n\n\
         #define NIN {nin_alloc}\n#define NU {m_alloc}\n\n\
         /* One instance: the controller, the held inputs and outputs, the parameters. */\n\
         typedef struct {{\n    {id}_controller ctl;\n    {id}_output out;\n    double in[NIN];\n\
         \x20   double u[NU];\n    int status;\n    int limiter;\n    int adaptation;\n    int robust;\n\
         \x20   int outer_loop;\n    fmi2CallbackFunctions cb;\n}} instance;\n\n\
         static void log_error(instance *x, const char *message)\n{{\n\
         \x20   if (x->cb.logger != NULL) {{\n\
         \x20       x->cb.logger(x->cb.componentEnvironment, \"{id}\", fmi2Error, \"logStatusError\", \"%s\", message);\n\
         \x20   }}\n}}\n\n\
         /* The parameters' defaults and a zero controller. */\n\
         static void start(instance *x)\n{{\n    {id}_init(&x->ctl);\n\
         \x20   for (int i = 0; i < NIN; ++i) {{\n        x->in[i] = 0.0;\n    }}\n\
         \x20   for (int i = 0; i < NU; ++i) {{\n        x->u[i] = 0.0;\n    }}\n\
         \x20   x->status = {st}_OK;\n    x->limiter = -1;\n    x->adaptation = 1;\n    x->robust = 1;\n\
         \x20   x->outer_loop = {up}_HAS_OUTER_LOOP;\n}}\n\n",
        sub = law.subsystem,
        nin_alloc = nin.max(1),
        m_alloc = m.max(1),
    );
    let _ = write!(
        s,
        "const char *fmi2GetTypesPlatform(void);\nconst char *fmi2GetVersion(void);\n\
         const char *fmi2GetTypesPlatform(void)\n{{\n    return \"default\";\n}}\n\n\
         const char *fmi2GetVersion(void)\n{{\n    return \"2.0\";\n}}\n\n\
         fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]);\n\
         fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])\n\
         {{\n    (void)c;\n    (void)on;\n    (void)n;\n    (void)cats;\n    return fmi2OK;\n}}\n\n\
         fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,\n\
         \x20   const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging);\n\
         fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,\n\
         \x20   const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)\n{{\n\
         \x20   const char *want = \"{guid}\";\n    instance *x;\n    int i = 0;\n\
         \x20   (void)name;\n    (void)location;\n    (void)visible;\n    (void)logging;\n\
         \x20   if (cb == NULL || cb->allocateMemory == NULL || cb->freeMemory == NULL || type != fmi2CoSimulation || guid == NULL) {{\n\
         \x20       return NULL;\n    }}\n\
         \x20   while (want[i] != '\\0' && guid[i] == want[i]) {{\n        ++i;\n    }}\n\
         \x20   if (want[i] != '\\0' || guid[i] != '\\0') {{\n        return NULL;\n    }}\n\
         \x20   x = (instance *)cb->allocateMemory(1, sizeof(instance));\n\
         \x20   if (x == NULL) {{\n        return NULL;\n    }}\n    x->cb = *cb;\n    start(x);\n    return x;\n}}\n\n\
         void fmi2FreeInstance(fmi2Component c);\nvoid fmi2FreeInstance(fmi2Component c)\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x != NULL) {{\n        x->cb.freeMemory(x);\n    }}\n}}\n\n"
    );
    // The simple lifecycle functions.
    for (f, args, body) in [
        (
            "fmi2SetupExperiment",
            "fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_defined, fmi2Real stop",
            "(void)tol_defined;\n    (void)tol;\n    (void)t0;\n    (void)stop_defined;\n    (void)stop;",
        ),
        ("fmi2EnterInitializationMode", "fmi2Component c", ""),
        ("fmi2ExitInitializationMode", "fmi2Component c", ""),
        ("fmi2Terminate", "fmi2Component c", ""),
    ] {
        let _ = write!(
            s,
            "fmi2Status {f}({args});\nfmi2Status {f}({args})\n{{\n    {body}\n    \
             return c == NULL ? fmi2Error : fmi2OK;\n}}\n\n"
        );
    }
    let _ = write!(
        s,
        "fmi2Status fmi2Reset(fmi2Component c);\nfmi2Status fmi2Reset(fmi2Component c)\n{{\n\
         \x20   if (c == NULL) {{\n        return fmi2Error;\n    }}\n    start((instance *)c);\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]);\n\
         fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n\
         \x20       if (vr[k] < {nin}u) {{\n            value[k] = x->in[vr[k]];\n\
         \x20       }} else if (vr[k] < {nin}u + {m}u) {{\n            value[k] = x->u[vr[k] - {nin}u];\n\
         \x20       }} else {{\n            log_error(x, \"fmi2GetReal: no such value reference\");\n            return fmi2Error;\n        }}\n\
         \x20   }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]);\n\
         fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n\
         \x20       if (vr[k] >= {nin}u) {{\n            log_error(x, \"fmi2SetReal: only the inputs can be set\");\n            return fmi2Error;\n        }}\n\
         \x20       x->in[vr[k]] = value[k];\n    }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]);\n\
         fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n\
         \x20       if (vr[k] == 0u) {{\n            value[k] = x->limiter;\n        }} else if (vr[k] == 1u) {{\n            value[k] = x->status;\n\
         \x20       }} else {{\n            log_error(x, \"fmi2GetInteger: no such value reference\");\n            return fmi2Error;\n        }}\n\
         \x20   }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]);\n\
         fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n\
         \x20       if (vr[k] != 0u || {id}_set_limiter(&x->ctl, value[k]) != {st}_OK) {{\n\
         \x20           log_error(x, \"fmi2SetInteger: only `limiter` can be set, to -1 or a limiter's number\");\n            return fmi2Error;\n        }}\n\
         \x20       x->limiter = value[k];\n    }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]);\n\
         fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n\
         \x20       if (vr[k] == 0u) {{\n            value[k] = x->adaptation;\n        }} else if (vr[k] == 1u) {{\n            value[k] = x->robust;\n\
         \x20       }} else if (vr[k] == 2u) {{\n            value[k] = x->outer_loop;\n\
         \x20       }} else {{\n            log_error(x, \"fmi2GetBoolean: no such value reference\");\n            return fmi2Error;\n        }}\n\
         \x20   }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]);\n\
         fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])\n{{\n\
         \x20   instance *x = (instance *)c;\n    if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   for (size_t k = 0; k < n; ++k) {{\n        int on = value[k] != 0;\n\
         \x20       if (vr[k] == 0u) {{\n            x->adaptation = on;\n            {id}_set_adaptation(&x->ctl, on);\n\
         \x20       }} else if (vr[k] == 1u) {{\n            x->robust = on;\n            {id}_set_robust(&x->ctl, on);\n\
         \x20       }} else if (vr[k] == 2u) {{\n            x->outer_loop = on;\n            {id}_set_outer_loop(&x->ctl, on);\n\
         \x20       }} else {{\n            log_error(x, \"fmi2SetBoolean: no such value reference\");\n            return fmi2Error;\n        }}\n\
         \x20   }}\n    return fmi2OK;\n}}\n\n\
         fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior);\n\
         fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)\n{{\n\
         \x20   instance *x = (instance *)c;\n    double samples;\n    long n;\n    (void)t;\n    (void)no_prior;\n\
         \x20   if (x == NULL) {{\n        return fmi2Error;\n    }}\n\
         \x20   /* A whole number of samples: h / DT within 1e-9 of an integer of at least 1. */\n\
         \x20   samples = h / {up}_DT;\n    n = (long)floor(samples + 0.5);\n\
         \x20   if (!(n >= 1) || fabs(samples - (double)n) > 1e-9 * (double)n) {{\n\
         \x20       log_error(x, \"fmi2DoStep: the step size must be a whole number of the controller's samples\");\n\
         \x20       return fmi2Error;\n    }}\n\
         \x20   for (long k = 0; k < n; ++k) {{\n\
         \x20       int status = {id}_step(&x->ctl, &x->in[0], &x->in[{l}], &x->in[{lne}], &x->in[{lnepg}], &x->out);\n\
         \x20       x->status = status;\n\
         \x20       if (status != {st}_OK) {{\n            log_error(x, {prefix}_status_text(status));\n            return fmi2Error;\n        }}\n\
         \x20       for (int j = 0; j < {m}; ++j) {{\n            x->u[j] = x->out.u[j];\n        }}\n\
         \x20   }}\n    return fmi2OK;\n}}\n\n",
        lne = l + ne,
        lnepg = l + ne + pg,
    );
    // What this FMU does not provide: an error, as FMI 2.0 requires the functions to exist.
    for (f, args) in [
        ("fmi2GetString", "fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]"),
        ("fmi2SetString", "fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]"),
        ("fmi2GetFMUstate", "fmi2Component c, fmi2FMUstate *s"),
        ("fmi2SetFMUstate", "fmi2Component c, fmi2FMUstate s"),
        ("fmi2FreeFMUstate", "fmi2Component c, fmi2FMUstate *s"),
        ("fmi2SerializedFMUstateSize", "fmi2Component c, fmi2FMUstate s, size_t *size"),
        ("fmi2SerializeFMUstate", "fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size"),
        ("fmi2DeSerializeFMUstate", "fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s"),
        ("fmi2GetDirectionalDerivative", "fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]"),
        ("fmi2SetRealInputDerivatives", "fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real value[]"),
        ("fmi2GetRealOutputDerivatives", "fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real value[]"),
        ("fmi2CancelStep", "fmi2Component c"),
        ("fmi2GetStatus", "fmi2Component c, const fmi2StatusKind s, fmi2Status *value"),
        ("fmi2GetRealStatus", "fmi2Component c, const fmi2StatusKind s, fmi2Real *value"),
        ("fmi2GetIntegerStatus", "fmi2Component c, const fmi2StatusKind s, fmi2Integer *value"),
        ("fmi2GetBooleanStatus", "fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value"),
        ("fmi2GetStringStatus", "fmi2Component c, const fmi2StatusKind s, fmi2String *value"),
    ] {
        let names: Vec<&str> = args
            .split(", ")
            .map(|a| {
                a.rsplit([' ', '*'])
                    .next()
                    .unwrap_or(a)
                    .trim_end_matches("[]")
            })
            .collect();
        let _ = write!(s, "fmi2Status {f}({args});\nfmi2Status {f}({args})\n{{\n");
        for n in &names {
            let _ = writeln!(s, "    (void){n};");
        }
        let _ = write!(
            s,
            "    if (c != NULL) {{\n        log_error((instance *)c, \"{f}: not provided by this FMU\");\n    }}\n\
             \x20   return fmi2Error;\n}}\n\n"
        );
    }
    s
}
