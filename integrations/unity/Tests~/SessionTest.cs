// Drives MeshgazeRecorder through a scripted two-trial session against the UnityEngine stub and
// writes recording.csv and scenes/ into the folder given as the first argument, with
// rendered.csv: the stimulus' pose at each frame of its trial. The Rust test
// crates/cli/tests/unity.rs builds and runs this program and checks what it wrote; the scenario's
// constants are repeated there. Also checks the XR input provider and the recorder's refusals;
// exits 1 on a failed check.
using System;
using System.Collections.Generic;
using System.IO;
using Meshgaze.Recorder;
using UnityEngine;
using UnityEngine.XR;

static class SessionTest
{
    const double FrameRate = 90.0;
    const double TrackerRate = 120.0;
    const int TrialAStart = 9, TrialAEnd = 99, TrialBStart = 120, TrialBEnd = 200;
    const int InvalidSample = 60; // index of the blink in the 120 Hz stream

    static int failures;

    static void Check(bool ok, string what)
    {
        if (!ok)
        {
            failures++;
            Console.Error.WriteLine("FAILED: " + what);
        }
    }

    static void Near(Vector3 a, Vector3 b, string what)
    {
        Check((a - b).magnitude < 1e-5f, what + ": " + a.x + "," + a.y + "," + a.z + " vs " + b.x + "," + b.y + "," + b.z);
    }

    // The scripted head: position and orientation as functions of the session time.
    static Vector3 HeadPosition(double t)
    {
        return new Vector3((float)(0.05 + 0.1 * t), (float)(1.6 + 0.02 * t), (float)(-0.3 + 0.05 * t));
    }

    static Quaternion HeadRotation(double t)
    {
        return Quaternion.AngleAxis((float)(20.0 + 8.0 * t), Vector3.up) * Quaternion.AngleAxis(-10f, Vector3.right);
    }

    // The gaze that looks from the eye at `eye` (head frame) to the world point `target`.
    static GazeSample Looking(double t, Vector3 eye, Vector3 target)
    {
        Quaternion q = HeadRotation(t);
        Vector3 origin = HeadPosition(t) + q * eye;
        return new GazeSample(t, eye, Quaternion.Inverse(q) * (target - origin), true);
    }

    static readonly Vector3 CentreA = new Vector3(0.1f, 1.45f, 1.2f);
    static readonly Vector3 CentreB = new Vector3(-0.25f, 1.3f, 0.9f);
    static readonly Vector3 EyeA = new Vector3(0.031f, -0.012f, 0.02f);
    static readonly Vector3 EyeB = new Vector3(-0.03f, 0.004f, 0.015f);

    static GazeSample TrialAGaze(double t)
    {
        if (Math.Abs(t * TrackerRate - InvalidSample) < 1e-6)
            return new GazeSample(t, EyeA, Vector3.zero, false);
        var target = CentreA + new Vector3((float)(0.1 * Math.Cos(3 * t)), (float)(0.1 * Math.Sin(3 * t)), 0f);
        return Looking(t, EyeA, target);
    }

    static GazeSample TrialBGaze(double t)
    {
        var target = CentreB + new Vector3((float)(0.05 * Math.Sin(2 * t)), (float)(0.04 * Math.Cos(2 * t)), 0f);
        return Looking(t, EyeB, target);
    }

    // A box in Unity's mesh-local axes, each triangle wound so that cross(b - a, c - a) points out.
    static Mesh Box()
    {
        var h = new Vector3(0.1f, 0.08f, 0.06f);
        var o = new Vector3(0.01f, 0f, -0.02f);
        var v = new Vector3[8];
        for (int i = 0; i < 8; i++)
            v[i] = o + new Vector3((i & 1) != 0 ? h.x : -h.x, (i & 2) != 0 ? h.y : -h.y, (i & 4) != 0 ? h.z : -h.z);
        var quads = new[] { new[] { 0, 4, 6, 2 }, new[] { 1, 3, 7, 5 }, new[] { 0, 1, 5, 4 },
                            new[] { 2, 6, 7, 3 }, new[] { 0, 2, 3, 1 }, new[] { 4, 5, 7, 6 } };
        var t = new List<int>();
        foreach (var q in quads) t.AddRange(new[] { q[0], q[1], q[2], q[0], q[2], q[3] });
        var mesh = new Mesh { vertices = v, triangles = t.ToArray() };
        var c = o;
        for (int i = 0; i < t.Count; i += 3)
        {
            Vector3 a = v[t[i]], b = v[t[i + 1]], d = v[t[i + 2]];
            Check(Vector3.Dot(Vector3.Cross(b - a, d - a), (a + b + d) * (1f / 3f) - c) > 0, "box triangle " + i / 3 + " faces out");
        }
        return mesh;
    }

    static void Frame(int k, Transform head, List<MeshgazeTurntable> turntables)
    {
        double t = k / FrameRate;
        Time.unscaledTimeAsDouble = t;
        Time.frameCount = k;
        head.position = HeadPosition(t);
        head.rotation = HeadRotation(t);
        foreach (var tt in turntables) MonoBehaviour.SendMessageTo(tt, "Update");
    }

    static void ExpectThrows<T>(Action a, string what) where T : Exception
    {
        try
        {
            a();
            Check(false, what + " was accepted");
        }
        catch (T)
        {
        }
    }

    static void Session(string dir)
    {
        var head = new GameObject("Main Camera").transform;
        var a = new GameObject("sphere_a");
        a.transform.position = CentreA;
        a.transform.rotation = Quaternion.Euler(0f, 30f, 0f);
        a.transform.localScale = new Vector3(0.6f, 0.6f, 0.6f);
        var turnA = a.AddComponent<MeshgazeTurntable>();
        turnA.speedDegPerSecond = 15f;
        turnA.startYawDeg = 10f;
        var b = new GameObject("box_b");
        b.transform.position = CentreB;
        b.transform.rotation = Quaternion.Euler(5f, -40f, 12f);
        b.transform.localScale = new Vector3(1.5f, 1.5f, 1.5f);
        b.AddComponent<MeshFilter>().sharedMesh = Box();
        var turnB = b.AddComponent<MeshgazeTurntable>();
        turnB.speedDegPerSecond = -20f;
        turnB.startYawDeg = 45f;
        var turntables = new List<MeshgazeTurntable> { turnA, turnB };

        var rec = new GameObject("Recorder").AddComponent<MeshgazeRecorder>();
        rec.head = head;
        rec.subjectId = "P07";
        rec.outputDirectory = dir;
        rec.provider = MeshgazeRecorder.ProviderKind.Custom;
        rec.GazeProvider = new ScriptedGazeProvider(TrialAGaze, TrackerRate);
        Frame(0, head, turntables);
        MonoBehaviour.SendMessageTo(rec, "Start");
        Check(rec.Recording, "the session starts in Start()");
        string partial = Path.Combine(dir, "recording.csv.partial");

        var rendered = new StreamWriter(Path.Combine(dir, "rendered.csv"));
        rendered.WriteLine("stimulus,time,px,py,pz,qx,qy,qz,qw");
        for (int k = 0; k <= TrialBEnd; k++)
        {
            Frame(k, head, turntables);
            // A trial controller's Update runs before the recorder's LateUpdate.
            if (k == TrialAStart)
            {
                ExpectThrows<ArgumentException>(() => rec.BeginTrial("a,b", a.transform, turnA), "a stimulus name with a comma");
                a.transform.localScale = new Vector3(0.6f, 0.6f, 0.61f);
                ExpectThrows<ArgumentException>(() => rec.BeginTrial("sphere_a", a.transform, turnA), "a non-uniform scale");
                a.transform.localScale = new Vector3(0.6f, 0.6f, 0.6f);
                a.transform.position = new Vector3(float.NaN, 0f, 0f);
                ExpectThrows<ArgumentException>(() => rec.BeginTrial("sphere_a", a.transform, turnA), "a NaN position");
                a.transform.position = CentreA;
                // The icosphere given to meshgaze is the file Unity imported (x negated by the importer).
                rec.BeginTrial("sphere_a", a.transform, turnA, MeshgazeRecorder.MeshAxes.ImportedRightHanded);
                ExpectThrows<InvalidOperationException>(() => rec.BeginTrial("box_b", b.transform, turnB), "a trial inside a trial");
            }
            if (k == TrialAEnd) rec.EndTrial();
            if (k == TrialAEnd + 1)
            {
                // Rows are on disk once a frame, before the session ends.
                long rows;
                using (var f = new FileStream(partial, FileMode.Open, FileAccess.Read, FileShare.ReadWrite))
                using (var r = new StreamReader(f))
                    rows = r.ReadToEnd().Split('\n').Length - 1;
                Check(rows == 2 + rec.RowsWritten, "the partial file holds every row after a frame: " + rows);
                Check(!File.Exists(Path.Combine(dir, "recording.csv")), "recording.csv appears only at the end");
                // Between trials the tracker switches to one sample a frame.
                rec.GazeProvider = new ScriptedGazeProvider(TrialBGaze, 0);
            }
            if (k == TrialBStart)
            {
                var moved = new GameObject("sphere_a moved").transform;
                moved.position = CentreA + Vector3.up;
                moved.localScale = a.transform.localScale;
                ExpectThrows<InvalidOperationException>(() => rec.BeginTrial("sphere_a", moved, null), "the same stimulus at another pose");
                rec.BeginTrial("box_b", b.transform, turnB);
            }
            if (k == TrialBEnd) rec.EndTrial();
            // The pose the stimulus is rendered at this frame, for the Rust test to compare with
            // the scene file's reading of the recorded yaw.
            Transform shown = k >= TrialAStart && k <= TrialAEnd ? a.transform
                            : k >= TrialBStart && k <= TrialBEnd ? b.transform : null;
            if (shown != null)
            {
                Vector3 p = shown.position;
                Quaternion q = shown.rotation;
                rendered.WriteLine(shown.name + "," + CanonicalCsvWriter.D(Time.unscaledTimeAsDouble) + "," +
                                   string.Join(",", Array.ConvertAll(new[] { p.x, p.y, p.z, q.x, q.y, q.z, q.w }, CanonicalCsvWriter.F)));
            }
            MonoBehaviour.SendMessageTo(rec, "LateUpdate");
        }
        rendered.Close();
        MonoBehaviour.SendMessageTo(rec, "OnApplicationQuit");
        Check(!rec.Recording, "the session ends on quit");
        Check(File.Exists(Path.Combine(dir, "recording.csv")) && !File.Exists(partial), "recording.csv is renamed into place");
        Check(rec.RowsWithoutHeadPose == 0, "every sample has a head pose");
        Check(rec.RowsWritten == 121 + 81, "rows written: " + rec.RowsWritten);
        ExpectThrows<IOException>(() => new CanonicalCsvWriter(Path.Combine(dir, "recording.csv")), "overwriting a recording");
    }

    static Dictionary<string, object> Features(params object[] kv)
    {
        var d = new Dictionary<string, object>();
        for (int i = 0; i < kv.Length; i += 2) d[(string)kv[i]] = kv[i + 1];
        return d;
    }

    // The XR input provider: tracking-space gaze into the head frame of the same frame's HMD pose.
    static void XRInput()
    {
        var hp = new Vector3(0.3f, 1.5f, -0.2f);
        var hq = Quaternion.Euler(-5f, 40f, 3f);
        var eye = new Vector3(0.01f, -0.02f, 0.03f);
        var local = Quaternion.Euler(10f, -15f, 0f);
        InputDevices.CenterEye = InputDevice.Make(InputDeviceCharacteristics.HeadMounted,
            Features("CenterEyePosition", hp, "CenterEyeRotation", hq));
        InputDevices.Connected.Clear();
        InputDevices.Connected.Add(InputDevice.Make(InputDeviceCharacteristics.EyeTracking | InputDeviceCharacteristics.HeadMounted,
            Features("gazePosition", hp + hq * eye, "gazeRotation", hq * local, "IsTracked", true,
                     "TrackingState", InputTrackingState.Position | InputTrackingState.Rotation)));
        var p = new XRInputGazeProvider();
        var got = new List<GazeSample>();
        p.Poll(3.5, got);
        Check(got.Count == 1 && got[0].time == 3.5 && got[0].valid, "one valid OpenXR sample a frame");
        Near(got[0].eyeOrigin, eye, "OpenXR eye origin in the head frame");
        Near(got[0].direction, local * Vector3.forward, "OpenXR gaze in the head frame");

        InputDevices.Connected.Clear();
        var l = new Vector3(-0.032f, 0f, 0.01f);
        var r = new Vector3(0.03f, 0.002f, 0.012f);
        var lq = Quaternion.Euler(2f, 6f, 0f);
        var rq = Quaternion.Euler(2f, -4f, 0f);
        var eyes = new Eyes { LeftPosition = hp + hq * l, RightPosition = hp + hq * r,
                              LeftRotation = hq * lq, RightRotation = hq * rq };
        InputDevices.Connected.Add(InputDevice.Make(InputDeviceCharacteristics.EyeTracking,
            Features("EyesData", eyes, "IsTracked", false)));
        got.Clear();
        p.Poll(4.0, got);
        Check(got.Count == 1 && !got[0].valid, "an untracked eyes device gives an invalid sample");
        Near(got[0].eyeOrigin, (l + r) * 0.5f, "cyclopean origin");
        Near(got[0].direction, (lq * Vector3.forward + rq * Vector3.forward).normalized, "cyclopean direction");

        InputDevices.CenterEye = default(InputDevice);
        got.Clear();
        p.Poll(4.5, got);
        Check(got.Count == 1 && !got[0].valid, "no HMD: an invalid sample");
    }

    static void HeadHistory()
    {
        var h = new HeadPoseHistory(1.0);
        Vector3 p;
        Quaternion q;
        Check(!h.TryGet(0.0, 0.05, out p, out q), "an empty history knows no pose");
        h.Add(0.0, Vector3.zero, Quaternion.identity);
        h.Add(0.1, new Vector3(1f, 0f, 0f), Quaternion.AngleAxis(20f, Vector3.up));
        Check(h.TryGet(0.025, 0.05, out p, out q), "between two frames");
        Near(p, new Vector3(0.25f, 0f, 0f), "interpolated position");
        Near(q * Vector3.forward, Quaternion.AngleAxis(5f, Vector3.up) * Vector3.forward, "slerped rotation");
        Check(!h.TryGet(-0.01, 0.05, out p, out q), "before the oldest frame");
        Check(h.TryGet(0.14, 0.05, out p, out q) && p.x == 1f, "held after the newest frame");
        Check(!h.TryGet(0.16, 0.05, out p, out q), "too long after the newest frame");
    }

    static int Main(string[] args)
    {
        if (args.Length != 1)
        {
            Console.Error.WriteLine("usage: SessionTest.exe OUTPUT_DIR");
            return 2;
        }
        Application.persistentDataPath = args[0];
        HeadHistory();
        XRInput();
        Session(args[0]);
        Console.WriteLine(failures == 0 ? "ok" : failures + " checks failed");
        return failures == 0 ? 0 : 1;
    }
}
