"""Hand check tool (docs/interop.md, embrace): wrap every FMU of an .ssp in a logging shim that
writes each FMI 2 call it gets, with its arguments and values (17 digits), to a file, and
forwards the call to the FMU's own binary. Run the wrapped file with two masters and diff what
they hand the FMU (which values, in which order, before which doStep).

    python docs/handchecks/fmi2_call_log.py IN.ssp OUT.ssp      # needs gcc and fmpy's C headers
    FMILOG=/tmp/log_ours cosim run SYSTEM_WRAPPING_OUT.ssd ...    # -> /tmp/log_ours.<binary>.so.log
    FMILOG=/tmp/log_oms  <OMSimulator run of OUT.ssp>

The shim is binaries/linux64/<name>.so; the FMU's own binary becomes <name>_real.so beside it
(loaded with RTLD_DEEPBIND on the first call). Not used by the tests.
"""
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile

fns = {
 "GetTypesPlatform": ("const char*", []),
 "GetVersion": ("const char*", []),
 "SetDebugLogging": ("fmi2Status", [("fmi2Component","c"),("fmi2Boolean","on"),("size_t","n"),("const fmi2String*","cats")]),
 "Instantiate": ("fmi2Component", [("fmi2String","name"),("fmi2Type","type"),("fmi2String","guid"),("fmi2String","loc"),("const fmi2CallbackFunctions*","cb"),("fmi2Boolean","vis"),("fmi2Boolean","log")]),
 "FreeInstance": ("void", [("fmi2Component","c")]),
 "SetupExperiment": ("fmi2Status", [("fmi2Component","c"),("fmi2Boolean","tolDef"),("fmi2Real","tol"),("fmi2Real","t0"),("fmi2Boolean","stopDef"),("fmi2Real","t1")]),
 "EnterInitializationMode": ("fmi2Status", [("fmi2Component","c")]),
 "ExitInitializationMode": ("fmi2Status", [("fmi2Component","c")]),
 "Terminate": ("fmi2Status", [("fmi2Component","c")]),
 "Reset": ("fmi2Status", [("fmi2Component","c")]),
 "GetReal": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("fmi2Real*","v")]),
 "GetInteger": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("fmi2Integer*","v")]),
 "GetBoolean": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("fmi2Boolean*","v")]),
 "GetString": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("fmi2String*","v")]),
 "SetReal": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2Real*","v")]),
 "SetInteger": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2Integer*","v")]),
 "SetBoolean": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2Boolean*","v")]),
 "SetString": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2String*","v")]),
 "GetFMUstate": ("fmi2Status", [("fmi2Component","c"),("fmi2FMUstate*","s")]),
 "SetFMUstate": ("fmi2Status", [("fmi2Component","c"),("fmi2FMUstate","s")]),
 "FreeFMUstate": ("fmi2Status", [("fmi2Component","c"),("fmi2FMUstate*","s")]),
 "SerializedFMUstateSize": ("fmi2Status", [("fmi2Component","c"),("fmi2FMUstate","s"),("size_t*","n")]),
 "SerializeFMUstate": ("fmi2Status", [("fmi2Component","c"),("fmi2FMUstate","s"),("fmi2Byte*","b"),("size_t","n")]),
 "DeSerializeFMUstate": ("fmi2Status", [("fmi2Component","c"),("const fmi2Byte*","b"),("size_t","n"),("fmi2FMUstate*","s")]),
 "GetDirectionalDerivative": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","a"),("size_t","na"),("const fmi2ValueReference*","b"),("size_t","nb"),("const fmi2Real*","dv"),("fmi2Real*","dz")]),
 "SetRealInputDerivatives": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2Integer*","o"),("const fmi2Real*","v")]),
 "GetRealOutputDerivatives": ("fmi2Status", [("fmi2Component","c"),("const fmi2ValueReference*","vr"),("size_t","n"),("const fmi2Integer*","o"),("fmi2Real*","v")]),
 "DoStep": ("fmi2Status", [("fmi2Component","c"),("fmi2Real","t"),("fmi2Real","h"),("fmi2Boolean","nosp")]),
 "CancelStep": ("fmi2Status", [("fmi2Component","c")]),
 "GetStatus": ("fmi2Status", [("fmi2Component","c"),("const fmi2StatusKind","k"),("fmi2Status*","v")]),
 "GetRealStatus": ("fmi2Status", [("fmi2Component","c"),("const fmi2StatusKind","k"),("fmi2Real*","v")]),
 "GetIntegerStatus": ("fmi2Status", [("fmi2Component","c"),("const fmi2StatusKind","k"),("fmi2Integer*","v")]),
 "GetBooleanStatus": ("fmi2Status", [("fmi2Component","c"),("const fmi2StatusKind","k"),("fmi2Boolean*","v")]),
 "GetStringStatus": ("fmi2Status", [("fmi2Component","c"),("const fmi2StatusKind","k"),("fmi2String*","v")]),
}


def c_source() -> str:
    out = ['#define _GNU_SOURCE', '#include <dlfcn.h>', '#include <stdio.h>', '#include <stdlib.h>',
           '#include <string.h>', '#include "fmi2Functions.h"',
           'static void *real = 0; static FILE *lg = 0;',
           'static void *sym(const char *n){ if(!real){ Dl_info i; dladdr((void*)&sym,&i); char p[4096]; '
           'strcpy(p,i.dli_fname); char *d=strrchr(p,\'.\'); strcpy(d,"_real.so"); '
           'real=dlopen(p,RTLD_NOW|RTLD_LOCAL|RTLD_DEEPBIND); if(!real){fprintf(stderr,"fmi2_call_log: %s\\n",dlerror()); exit(3);} '
           'char q[4096]; const char *e=getenv("FMILOG"); snprintf(q,sizeof q,"%s.%s.log", e?e:"/tmp/fmilog", '
           'strrchr(i.dli_fname,\'/\')+1); lg=fopen(q,"a"); } return dlsym(real,n); }']
    for n, (ret, args) in fns.items():
        sig = ", ".join(f"{t} {a}" for t, a in args) or "void"
        call = ", ".join(a for t, a in args)
        typ = f"fmi2{n}TYPE"
        out.append(f'{ret} fmi2{n}({sig}) {{')
        out.append(f'  static {typ} *f = 0; if(!f) f = ({typ}*)sym("fmi2{n}");')
        if ret == "void":
            out += [f'  f({call});', f'  fprintf(lg,"{n}\\n"); fflush(lg);', '}']
            continue
        out.append(f'  {ret} r = f({call});')
        if n in ("SetReal", "GetReal"):
            out.append(f'  fprintf(lg,"{n} r=%d n=%zu",(int)r,n); for(size_t k=0;k<n;k++) '
                       'fprintf(lg," %u=%.17g",vr[k],v[k]); fprintf(lg,"\\n"); fflush(lg);')
        elif n in ("SetInteger", "GetInteger", "SetBoolean", "GetBoolean"):
            out.append(f'  fprintf(lg,"{n} r=%d n=%zu",(int)r,n); for(size_t k=0;k<n;k++) '
                       'fprintf(lg," %u=%d",vr[k],(int)v[k]); fprintf(lg,"\\n"); fflush(lg);')
        elif n in ("SetString", "GetString"):
            out.append(f'  fprintf(lg,"{n} r=%d n=%zu",(int)r,n); for(size_t k=0;k<n;k++) '
                       'fprintf(lg," %u=%s",vr[k],v[k]?v[k]:"(null)"); fprintf(lg,"\\n"); fflush(lg);')
        elif n == "DoStep":
            out.append('  fprintf(lg,"DoStep r=%d t=%.17g h=%.17g nosp=%d\\n",(int)r,t,h,(int)nosp); fflush(lg);')
        elif n == "SetupExperiment":
            out.append('  fprintf(lg,"SetupExperiment r=%d tolDef=%d tol=%.17g t0=%.17g stopDef=%d t1=%.17g\\n",'
                       '(int)r,(int)tolDef,tol,t0,(int)stopDef,t1); fflush(lg);')
        elif n == "Instantiate":
            out.append('  sym("x"); fprintf(lg,"Instantiate name=%s type=%d guid=%s vis=%d log=%d\\n",'
                       'name,(int)type,guid,(int)vis,(int)log); fflush(lg);')
        elif ret != "const char*":
            out.append(f'  fprintf(lg,"{n} r=%d\\n",(int)r); fflush(lg);')
        out += ['  return r;', '}']
    return "\n".join(out) + "\n"


def build(work: str) -> str:
    import fmpy
    inc = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    src, so = os.path.join(work, "fmi2_call_log.c"), os.path.join(work, "fmi2_call_log.so")
    with open(src, "w") as f:
        f.write(c_source())
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", f"-I{inc}", "-o", so, src, "-ldl"], check=True)
    return so


def wrap_fmu(data: bytes, shim: str) -> bytes:
    import io
    zin = zipfile.ZipFile(io.BytesIO(data))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            body = zin.read(item.filename)
            if item.filename.startswith("binaries/linux64/") and item.filename.endswith(".so"):
                zout.writestr(item.filename[:-3] + "_real.so", body)
                with open(shim, "rb") as f:
                    zout.writestr(item.filename, f.read())
            else:
                zout.writestr(item, body)
    return buf.getvalue()


def main(src: str, dest: str) -> None:
    work = tempfile.mkdtemp(prefix="fmi2_call_log_")
    try:
        shim = build(work)
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                body = zin.read(item.filename)
                zout.writestr(item, wrap_fmu(body, shim) if item.filename.endswith(".fmu") else body)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"wrote {dest}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
